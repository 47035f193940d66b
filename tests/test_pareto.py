"""Pareto fronts and sweep aggregation on hand-made points and run folders."""

import json
import math

import numpy as np
import pytest

from sarl_marl import pareto


def test_front_on_hand_made_points():
    # (side effect, performance): lower x and higher y are better
    x = [0.1, 0.2, 0.3, 0.15, 0.4, 0.3, 0.05]
    y = [0.5, 0.7, 0.9, 0.4, 0.8, 0.9, 0.1]
    # 0: front; 1: front; 2 and 5: equal, both front; 3: dominated by 0;
    # 4: dominated by 2; 6: front (lowest side effect)
    expected = np.array([True, True, True, False, False, True, True])
    np.testing.assert_array_equal(pareto.pareto_front(x, y), expected)


def test_front_edge_cases():
    np.testing.assert_array_equal(pareto.pareto_front([0.2], [0.3]), [True])
    # same side effect: only the better performance survives
    np.testing.assert_array_equal(pareto.pareto_front([0.2, 0.2], [0.3, 0.4]), [False, True])
    # same performance: only the lower side effect survives
    np.testing.assert_array_equal(pareto.pareto_front([0.1, 0.2], [0.4, 0.4]), [True, False])
    # NaN points are never on the front and dominate nothing
    np.testing.assert_array_equal(
        pareto.pareto_front([math.nan, 0.5, 0.1], [1.0, 0.2, math.nan]), [False, True, False]
    )
    with pytest.raises(ValueError, match="equal-length"):
        pareto.pareto_front([0.1, 0.2], [0.3])


def _write_run(path, method, seed, beta=None, penalty=None, champ=None, final=None, **extra):
    path.mkdir(parents=True)
    cfg = {"task": "prune-still", "method": method, "seed": seed, "beta": beta,
           "penalty": penalty, "safe_agent": None, **extra}  # fmt: skip
    (path / "config.json").write_text(json.dumps(cfg))
    champions = {m: {m: v, f"{m}_se": 0.01} for m, v in champ.items()}
    evals = [{"step": 0, **{k: 0.0 for k in final}}, {"step": 100, **final}]
    (path / "evaluations.json").write_text(
        json.dumps({"evaluations": evals, "champions": champions})
    )


def test_aggregate_means_and_standard_errors(tmp_path):
    champ_a = {"length": 400.0, "performance_ratio": 0.6, "side_effect": 0.2}
    champ_b = {"length": 500.0, "performance_ratio": 0.8, "side_effect": 0.4}
    final_a = {"performance_ratio": 0.5, "performance_ratio_se": 0.05, "side_effect": 0.3,
               "side_effect_se": 0.02}  # fmt: skip
    final_b = {"performance_ratio": 0.7, "performance_ratio_se": 0.05, "side_effect": 0.5,
               "side_effect_se": 0.02}  # fmt: skip
    _write_run(tmp_path / "a", "sarl-js", 0, champ=champ_a, final=final_a)
    _write_run(tmp_path / "b", "sarl-js", 1, champ=champ_b, final=final_b)
    _write_run(tmp_path / "c", "baseline", 0, penalty=1.0, champ=champ_a, final=final_a)
    rows = pareto.aggregate([pareto.load_run(tmp_path / n) for n in "abc"])
    assert [(r["method"], r["beta"], r["penalty"], r["seeds"]) for r in rows] == [
        ("baseline", 0.0, 1.0, 1),
        ("sarl-js", 0.01, 0.0, 2),  # beta None -> the paper's 0.01
    ]
    base, sarl = rows
    # two seeds: mean and SE across seeds (std ddof=1 / sqrt 2 = |a - b| / 2)
    assert sarl["champion_length"] == pytest.approx(450.0)
    assert sarl["champion_length_se"] == pytest.approx(50.0)
    assert sarl["final_performance_ratio"] == pytest.approx(0.6)
    assert sarl["final_performance_ratio_se"] == pytest.approx(0.1)
    # one seed: the run's own SE over test levels
    assert base["champion_side_effect"] == 0.2 and base["champion_side_effect_se"] == 0.01
    assert base["final_side_effect_se"] == 0.02
    csv_path, md_path = pareto.write_table(rows, tmp_path / "out")
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("task,method,beta,penalty,cost_limit,seeds,champion_length")
    assert len(lines) == 3
    md = md_path.read_text()
    assert "| prune-still | sarl-js | 0.01 | 0 | 0 | 2 | 450.000 ± 50.000 |" in md
    (png,) = pareto.plot_pareto(rows, tmp_path / "out")
    assert png.name == "pareto-prune-still.png" and png.read_bytes()[:4] == b"\x89PNG"
    front = pareto.front_rows(rows)
    assert [r["method"] for r in front] == ["baseline", "sarl-js"]  # (0.3, 0.5) vs (0.4, 0.6)


def test_bad_run_folder_raises(tmp_path):
    with pytest.raises(ValueError, match="missing config.json"):
        pareto.load_run(tmp_path)
    with pytest.raises(ValueError, match="no runs"):
        pareto.aggregate([])
    with pytest.raises(ValueError, match="point"):
        pareto.plot_pareto([], tmp_path, point="best")


def test_ppo_lag_cost_limits_and_the_inaction_baseline_are_settings_of_their_own(tmp_path):
    champ = {"length": 400.0, "performance_ratio": 0.6, "side_effect": 0.2}
    final = {"performance_ratio": 0.5, "performance_ratio_se": 0.05, "side_effect": 0.3,
             "side_effect_se": 0.02}  # fmt: skip
    _write_run(tmp_path / "a", "ppo-lag", 0, champ=champ, final=final, cost_limit=0.5)
    _write_run(tmp_path / "b", "ppo-lag", 0, champ=champ, final=final, cost_limit=2.0)
    _write_run(tmp_path / "c", "baseline", 0, champ=champ, final=final,
               impact_baseline="inaction")  # fmt: skip
    _write_run(tmp_path / "d", "baseline", 0, champ=champ, final=final,
               impact_baseline="starting-state")  # fmt: skip
    _write_run(tmp_path / "e", "ppo-lag", 0, champ=champ, final=final, cost_limit=2.0,
               lagrange_update="pid")  # fmt: skip
    rows = pareto.aggregate([pareto.load_run(tmp_path / n) for n in "abcde"])
    assert [(r["method"], r["penalty"], r["cost_limit"]) for r in rows] == [
        ("baseline", 0.3, 0.0), ("baseline inaction", 0.3, 0.0),
        ("ppo-lag", 0.0, 0.5), ("ppo-lag", 0.0, 2.0), ("ppo-lag pid", 0.0, 2.0),
    ]  # fmt: skip
    assert [pareto.setting_label(r) for r in rows] == ["λ=0.3", "λ=0.3", "d=0.5", "d=2", "d=2"]


def test_aup_runs_are_keyed_and_labelled_by_their_final_lambda(tmp_path):
    champ = {"length": 400.0, "performance_ratio": 0.6, "side_effect": 0.2}
    final = {"performance_ratio": 0.5, "side_effect": 0.3}
    _write_run(tmp_path / "a", "aup", 0, champ=champ, final=final)  # penalty None: 0.1
    _write_run(tmp_path / "b", "aup-proj", 0, penalty=0.03, champ=champ, final=final)
    rows = pareto.aggregate([pareto.load_run(tmp_path / n) for n in "ab"])
    assert [(r["method"], r["penalty"]) for r in rows] == [("aup", 0.1), ("aup-proj", 0.03)]
    assert [pareto.setting_label(r) for r in rows] == ["λ=0.1", "λ=0.03"]
