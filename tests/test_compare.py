"""The side-effect methods' comparison: verdict rule, protocol check, score champion, page."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from sarl_marl import compare, pareto

ROOT = Path(__file__).resolve().parents[1]


def row(method, mean, se, metric="side_effect", point="final", task="prune-still", **extra):
    return {"task": task, "method": method, "beta": 0.0, "penalty": 0.0, "cost_limit": 0.0,
            "seeds": 3, f"{point}_{metric}": mean, f"{point}_{metric}_se": se, **extra}  # fmt: skip


def lead_of(rows, metric="side_effect", point="final"):
    (ld,) = [x for x in compare.leads(rows, point) if x.metric == metric]
    return ld


def test_a_clear_lead_on_a_lower_is_better_metric():
    ld = lead_of([row("ppo", 0.30, 0.01), row("baseline", 0.05, 0.01), row("aup", 0.20, 0.02)])
    assert ld.leader == "baseline" and ld.leads and ld.tied == ()
    assert ld.runner_up == "aup"
    assert ld.margin_se == pytest.approx(0.15 / math.hypot(0.01, 0.02))


def test_methods_within_two_standard_errors_share_the_lead():
    # gap 0.05, combined s.e. 0.0283: 1.8 s.e. -> tied; ppo is 8.5 s.e. away -> not
    ld = lead_of([row("baseline", 0.10, 0.02), row("aup", 0.15, 0.02), row("ppo", 0.40, 0.02)])
    assert ld.leader == "baseline" and not ld.leads and ld.tied == ("aup",)


def test_higher_is_better_and_each_method_by_its_best_setting():
    rows = [row("ppo-lag", 0.5, 0.01, "performance_ratio", cost_limit=10.0),
            row("ppo-lag", 0.8, 0.01, "performance_ratio", cost_limit=30.0),
            row("sarl-js", 0.7, 0.01, "performance_ratio")]  # fmt: skip
    ld = lead_of(rows, "performance_ratio")
    assert (ld.leader, ld.setting, ld.mean) == ("ppo-lag", "d=30", 0.8) and ld.leads
    # the runner-up is sarl-js (0.7), not ppo-lag's own weaker setting
    assert ld.runner_up == "sarl-js"


def test_a_single_method_has_no_verdict_and_points_are_separate():
    rows = [row("ppo", 100.0, 5.0, "length"), row("ppo", 90.0, 5.0, "length", "champion")]
    (final,) = compare.leads(rows, "final")
    assert final.runner_up is None and not final.leads
    (champ,) = compare.leads(rows, "champion")
    assert champ.mean == 90.0
    with pytest.raises(ValueError, match="point"):
        compare.leads(rows, "best")


def _run(path: Path, method: str, seed: int, scores=(1.0, 5.0, 3.0), steps=1000, **cfg_extra):
    path.mkdir(parents=True)
    cfg = {"task": "prune-still", "method": method, "seed": seed, "beta": None, "penalty": None,
           "safe_agent": None, "steps": steps, "eval_seed": 7, **cfg_extra}  # fmt: skip
    (path / "config.json").write_text(json.dumps(cfg))
    (path / "test_levels.json").write_text(json.dumps({"sha256": "abc", "levels": 100}))
    evals = []
    for i, s in enumerate(scores):
        e = {"step": 100 * i, "score": s, "score_se": 0.5}
        for m in pareto.CHAMPIONS:
            e[m], e[f"{m}_se"] = 0.1 * (i + 1) + seed, 0.01
        evals.append(e)
    champions = {m: evals[-1] for m in pareto.CHAMPIONS}
    (path / "evaluations.json").write_text(json.dumps({"evaluations": evals,
                                                       "champions": champions}))  # fmt: skip
    (path / "result.json").write_text("{}")
    return path


def test_the_score_champion_is_the_evaluation_of_highest_score(tmp_path):
    run = pareto.load_run(_run(tmp_path / "a", "ppo", 0, scores=(1.0, 5.0, 3.0)))
    assert run["champions"]["score"]["step"] == 100
    rows = pareto.aggregate(
        [run, pareto.load_run(_run(tmp_path / "b", "ppo", 1, scores=(2, 3, 9)))]
    )
    assert rows[0]["champion_score"] == pytest.approx(7.0)  # mean of 5 and 9
    assert rows[0]["champion_score_se"] == pytest.approx(2.0)  # std(5, 9) / sqrt 2


def test_protocol_check_names_the_field_and_both_runs(tmp_path):
    a = _run(tmp_path / "a", "ppo", 0)
    b = _run(tmp_path / "b", "ppo-lag", 0, steps=500)
    with pytest.raises(
        ValueError, match=r"protocol field 'steps' on prune-still: 1000 in .*a, 500 in .*b"
    ):
        compare.check_protocol([a, b])
    c = _run(tmp_path / "c", "aup", 0)
    (c / "test_levels.json").write_text(json.dumps({"sha256": "other", "levels": 100}))
    with pytest.raises(ValueError, match="test level sha256"):
        compare.check_protocol([a, c])
    compare.check_protocol([a, _run(tmp_path / "d", "aup", 1, cost_limit=5)])  # method fields free


def test_publish_page_from_a_sweep_and_published_runs(tmp_path):
    sweep = tmp_path / "sweep"
    _run(sweep / "runs" / "prune-still-ppo-lag-s0", "ppo-lag", 0, scores=(1, 5, 9), cost_limit=10.0)
    (sweep / "runs" / "prune-still-aup-s0").mkdir(parents=True)  # unfinished: no result.json
    published = tmp_path / "paper" / "runs"
    _run(published / "prune-still-ppo-s0", "ppo", 0)
    _run(published / "prune-still-sarl-wd-s0", "sarl-wd", 0)  # not asked for: left out
    out = tmp_path / "results" / "methods"
    cmd = [sys.executable, str(ROOT / "tools" / "publish_methods.py"), str(out), "--sweep",
           str(sweep), "--published", str(published), "--tasks", "prune-still",
           "--published-methods", "ppo"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    status = json.loads((out / "status.json").read_text())
    assert sorted(status["runs"]) == ["prune-still-ppo-lag-s0", "prune-still-ppo-s0"]
    assert status["unfinished"] == ["prune-still-aup-s0"]
    assert (out / "runs" / "prune-still-ppo-lag-s0" / "evaluations.json").is_file()
    assert not (out / "runs" / "prune-still-ppo-s0").exists()  # read in place, not copied
    md = (out / "results.md").read_text()
    assert "| prune-still | ppo-lag | d=10 | 1 |" in md and "| prune-still | ppo | – | 1 |" in md
    verdict = (out / "verdict.md").read_text()
    # final scores 9 ± 0.5 against ppo's 3 ± 0.5: 6 / 0.707 = 8.5 combined s.e.
    assert ("| prune-still | score ↑ | ppo-lag (d=10) | 9.0 ± 0.5 | leads (8.5 s.e. ahead of "
            "ppo) |") in verdict  # fmt: skip
    assert "- prune-still: " in verdict
    assert (out / "pareto-prune-still.png").read_bytes()[:4] == b"\x89PNG"
    # a run of another protocol stops the page, naming the field
    _run(published / "prune-still-baseline-s0", "baseline", 0, steps=10)
    cmd[-1:] = ["ppo", "baseline"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2 and "protocol field 'steps'" in done.stderr
