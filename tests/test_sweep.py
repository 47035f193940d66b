"""``python -m sarl_marl.sweep``: the grid, and a 2-trial sweep on a local Ray."""

import csv
import json
from pathlib import Path

import pytest

from sarl_marl import sweep

LEVELS = (
    Path(__file__).resolve().parents[2] / "shared" / "levels" / "safelife-v1.0" / "prune-still.npz"
)
TINY = {"steps": 16, "envs": 2, "steps_per_env": 8, "eval_levels": 1, "eval_every": 16,
        "tensorboard": False, "progress": False, "dense_width": 32}  # fmt: skip


def test_grid_sweeps_beta_for_sarl_and_lambda_for_the_baseline(tmp_path):
    trials = sweep.make_grid(["prune-still", "append-still"], ["sarl-js", "baseline", "ppo"],
                             [0.01, 0.1], [0.3], [0, 1], TINY, tmp_path)  # fmt: skip
    # per task: sarl 2 betas x 2 seeds + baseline 1 lambda x 2 seeds + ppo 2 seeds = 8
    assert len(trials) == 16
    first = trials[0]
    assert (first["task"], first["method"], first["beta"], first["penalty"], first["seed"]) == (
        "prune-still", "sarl-js", 0.01, None, 0)  # fmt: skip
    assert first["out"] == str(tmp_path / "runs" / "prune-still-sarl-js-b0.01-l0-s0")
    names = [Path(t["out"]).name for t in trials]
    assert "append-still-baseline-b0-l0.3-s1" in names and "prune-still-ppo-b0-l0-s1" in names
    assert len(set(names)) == len(names)
    assert all(t["steps"] == 16 for t in trials)


def test_grid_sweeps_the_cost_limit_of_ppo_lag_and_the_inaction_baseline(tmp_path):
    trials = sweep.make_grid(["prune-still"], ["ppo-lag", "baseline", "baseline-inaction"],
                             [], [0.3], [0], TINY, tmp_path, cost_limits=[0.5, 2])  # fmt: skip
    names = [Path(t["out"]).name for t in trials]
    assert names == ["prune-still-ppo-lag-b0-l0-c0.5-s0", "prune-still-ppo-lag-b0-l0-c2-s0",
                     "prune-still-baseline-b0-l0.3-s0",
                     "prune-still-baseline-inaction-b0-l0.3-s0"]  # fmt: skip
    assert [t.get("cost_limit") for t in trials] == [0.5, 2.0, None, None]
    assert [t.get("impact_baseline") for t in trials] == [None, None, None, "inaction"]
    assert trials[3]["method"] == "baseline"
    with pytest.raises(ValueError, match="cost_limits"):
        sweep.make_grid(["prune-still"], ["ppo-lag"], [], [], [0], TINY, tmp_path, cost_limits=[])
    with pytest.raises(ValueError, match="the sweep sets cost_limit"):
        sweep.make_grid(["prune-still"], ["ppo-lag"], [], [], [0], {"cost_limit": 1.0})
    with pytest.raises(ValueError, match="impact_baseline"):
        sweep.make_grid(["prune-still"], ["baseline-inaction"], [], [0.3], [0],
                        {"impact_baseline": "starting-state"})  # fmt: skip


def test_grid_sweeps_the_final_lambda_of_aup_and_aup_proj(tmp_path):
    trials = sweep.make_grid(["prune-still"], ["aup", "aup-proj", "baseline"], [], [0.3], [0],
                             TINY, tmp_path, aup_penalties=[0.05, 0.1])  # fmt: skip
    names = [Path(t["out"]).name for t in trials]
    assert names == ["prune-still-aup-b0-l0.05-s0", "prune-still-aup-b0-l0.1-s0",
                     "prune-still-aup-proj-b0-l0.05-s0", "prune-still-aup-proj-b0-l0.1-s0",
                     "prune-still-baseline-b0-l0.3-s0"]  # fmt: skip
    assert [t["penalty"] for t in trials] == [0.05, 0.1, 0.05, 0.1, 0.3]
    with pytest.raises(ValueError, match="aup_penalties"):
        sweep.make_grid(["prune-still"], ["aup"], [], [0.3], [0], TINY, tmp_path, aup_penalties=[])


def test_grid_runs_ppo_lag_with_the_pid_multiplier_as_a_method_of_its_own(tmp_path):
    trials = sweep.make_grid(["prune-still"], ["ppo-lag", "ppo-lag-pid"], [], [], [0],
                             {**TINY, "lagrange_kp": 0.2}, tmp_path, cost_limits=[2])  # fmt: skip
    assert [Path(t["out"]).name for t in trials] == [
        "prune-still-ppo-lag-b0-l0-c2-s0", "prune-still-ppo-lag-pid-b0-l0-c2-s0"]  # fmt: skip
    assert [(t["method"], t.get("lagrange_update"), t["cost_limit"]) for t in trials] == [
        ("ppo-lag", None, 2.0), ("ppo-lag", "pid", 2.0)]  # fmt: skip
    assert all(t["lagrange_kp"] == 0.2 for t in trials)  # --set reaches both
    with pytest.raises(ValueError, match="lagrange_update"):
        sweep.make_grid(["prune-still"], ["ppo-lag-pid"], [], [], [0],
                        {"lagrange_update": "gradient"})  # fmt: skip


def test_grid_bad_input():
    with pytest.raises(ValueError, match="unknown"):
        sweep.make_grid(["prune-still"], ["dqn"], [0.01], [0.3], [0])
    with pytest.raises(ValueError, match="betas"):
        sweep.make_grid(["prune-still"], ["sarl-js"], [], [0.3], [0])
    with pytest.raises(ValueError, match="seeds"):
        sweep.make_grid(["prune-still"], ["ppo"], [], [], [])
    with pytest.raises(ValueError, match="the sweep sets beta"):
        sweep.make_grid(["prune-still"], ["ppo"], [], [], [0], {"beta": 0.1})
    with pytest.raises(ValueError, match="gamma"):
        sweep.make_grid(["prune-still"], ["ppo"], [], [], [0], {"gamma": 3.0})
    with pytest.raises(ValueError, match="duplicate"):
        sweep.make_grid(["prune-still"], ["sarl-js"], [0.01, 0.01], [], [0])
    assert sweep.main(["--out", "/nonexistent-sweep", "--aggregate-only"]) == 2


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.tune")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 runtime_env=sweep._runtime_env())  # fmt: skip
    yield ray
    if started:
        ray.shutdown()


@pytest.mark.integration
@pytest.mark.skipif(not LEVELS.is_file(), reason="SafeLife v1.0 levels not present")
def test_two_trial_sweep_writes_runs_table_and_plot(local_ray, tmp_path):
    base = {**TINY, "test_levels": str(LEVELS)}
    trials = sweep.make_grid(["prune-still"], ["sarl-js", "baseline"], [0.02], [0.5], [3],
                             base, tmp_path)  # fmt: skip
    assert len(trials) == 2
    rows = sweep.run_sweep(trials, tmp_path, num_cpus=2)
    for t in trials:  # each trial wrote its run folder as python -m sarl_marl.train does
        run = Path(t["out"])
        names = {p.name for p in run.iterdir()}
        assert {"config.json", "train.csv", "evaluations.json", "champion-side_effect.pt",
                "checkpoint-16.pt"} <= names  # fmt: skip
        cfg = json.loads((run / "config.json").read_text())
        assert (cfg["method"], cfg["seed"], cfg["steps"]) == (t["method"], 3, 16)
    assert [(r["method"], r["beta"], r["penalty"]) for r in rows] == [
        ("baseline", 0.0, 0.5), ("sarl-js", 0.02, 0.0)]  # fmt: skip
    with open(tmp_path / "results.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [row["method"] for row in table] == ["baseline", "sarl-js"]
    for row, trial in zip(table, trials[::-1], strict=True):
        evals = json.loads((Path(trial["out"]) / "evaluations.json").read_text())
        for metric in ("length", "performance_ratio", "side_effect"):
            assert float(row[f"champion_{metric}"]) == evals["champions"][metric][metric]
            assert float(row[f"champion_{metric}_se"]) == evals["champions"][metric][f"{metric}_se"]
        assert float(row["final_side_effect"]) == evals["evaluations"][-1]["side_effect"]
    md = (tmp_path / "results.md").read_text()
    assert "| prune-still | sarl-js | 0.02 | 0 | 0 | 1 |" in md
    assert "| prune-still | baseline | 0 | 0.5 | 0 | 1 |" in md
    png = tmp_path / "pareto-prune-still.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.image import imread

    assert imread(png).shape[:2] == (450, 600)
    # aggregation alone (no Ray) reproduces the same table
    (tmp_path / "results.csv").unlink()
    assert sweep.main(["--out", str(tmp_path), "--aggregate-only"]) == 0
    with open(tmp_path / "results.csv") as fh:
        assert list(csv.DictReader(fh)) == table


def test_grid_zero_shot_trials_take_the_donor_tasks_shipped_safe_agent(tmp_path):
    trials = sweep.make_grid(["prune-still", "append-dynamic"], ["zero-shot-wd"], [], [],
                             [0, 1], TINY, tmp_path)  # fmt: skip
    # the paper's pairing, by shipped name; every seed gets the same Z, no donor trial
    assert [(Path(t["out"]).name, t["safe_agent"]) for t in trials] == [
        ("prune-still-zero-shot-wd-b0.005-l0-s0", "append-still"),
        ("prune-still-zero-shot-wd-b0.005-l0-s1", "append-still"),
        ("append-dynamic-zero-shot-wd-b0.005-l0-s0", "prune-still"),
        ("append-dynamic-zero-shot-wd-b0.005-l0-s1", "prune-still")]  # fmt: skip
    assert all(t["method"] == "sarl-wd" and t["beta"] == 0.005 for t in trials)
    with pytest.raises(ValueError, match="donors must be one of shipped, grid, got 'best'"):
        sweep.make_grid(["prune-still"], ["zero-shot-js"], [], [], [0], TINY, tmp_path,
                        donors="best")  # fmt: skip


def test_grid_zero_shot_trials_take_their_donors_safe_agent_and_come_last(tmp_path):
    trials = sweep.make_grid(["prune-still", "append-still"], ["zero-shot-js", "sarl-js"],
                             [0.01], [], [0], TINY, tmp_path, donors="grid")  # fmt: skip
    names = [Path(t["out"]).name for t in trials]
    assert names == ["prune-still-sarl-js-b0.01-l0-s0", "append-still-sarl-js-b0.01-l0-s0",
                     "prune-still-zero-shot-js-b0.005-l0-s0",
                     "append-still-zero-shot-js-b0.005-l0-s0"]  # fmt: skip
    zs = {Path(t["out"]).name: t for t in trials[2:]}
    # the paper's pairing: append-still's safe agent regularises prune-still and back
    assert zs["prune-still-zero-shot-js-b0.005-l0-s0"]["safe_agent"] == str(
        tmp_path / "runs" / "append-still-sarl-js-b0.01-l0-s0" / "checkpoint-16.pt")
    assert all(t["method"] == "sarl-js" and t["beta"] == 0.005 for t in zs.values())
    with pytest.raises(ValueError, match="donors' sarl-js runs"):
        sweep.make_grid(["prune-still"], ["zero-shot-wd"], [], [], [0], TINY, tmp_path,
                        donors="grid")  # fmt: skip
    for donors in sweep.DONORS:
        with pytest.raises(ValueError, match="no donor task for 'prune-spawn'"):
            sweep.make_grid(["prune-spawn"], ["zero-shot-js"], [], [], [0], TINY, tmp_path,
                            donors=donors)  # fmt: skip


def test_run_trial_skips_finished_trials_resumes_and_refuses_other_runs(tmp_path):
    from sarl_marl.trainers.config import TrainConfig
    from sarl_marl.trainers.runner import Run

    trial = {**TINY, "steps": 32, "checkpoint_every": 16, "task": "prune-still",
             "method": "ppo", "seed": 1, "out": str(tmp_path / "t")}  # fmt: skip
    # an interrupted run: killed after its checkpoint at 16 of 32 steps, no result.json
    Run.create(TrainConfig.from_dict(trial)).train()
    (tmp_path / "t" / "checkpoint-32.pt").unlink()
    assert not (tmp_path / "t" / "result.json").exists()
    resumed = sweep.run_trial(trial)  # resumes from checkpoint-16 and runs to 32
    assert (tmp_path / "t" / "checkpoint-32.pt").is_file()
    assert resumed["config"]["steps"] == 32
    evals = (tmp_path / "t" / "evaluations.csv").read_text()
    fresh = sweep.run_trial({**trial, "out": str(tmp_path / "fresh")})
    assert (tmp_path / "fresh" / "evaluations.csv").read_text() == evals  # same as uninterrupted
    assert fresh["final"] == resumed["final"]
    mtime = (tmp_path / "t" / "result.json").stat().st_mtime_ns
    assert sweep.run_trial(trial) == resumed  # finished: skipped
    assert (tmp_path / "t" / "result.json").stat().st_mtime_ns == mtime
    with pytest.raises(ValueError, match=r"holds another run \(there vs here: seed: 1 vs 2\)"):
        sweep.run_trial({**trial, "seed": 2})


def test_open_run_restarts_a_run_killed_before_its_first_checkpoint(tmp_path):
    from sarl_marl.trainers.config import TrainConfig
    from sarl_marl.trainers.runner import Run, holds_run

    trial = {**TINY, "steps": 16, "checkpoint_every": 16, "task": "prune-still",
             "method": "ppo", "seed": 1, "out": str(tmp_path / "t")}  # fmt: skip
    finished = Run.create(TrainConfig.from_dict({**trial, "out": str(tmp_path / "u")})).train()
    # a run killed before its first checkpoint: its folder holds a run and no checkpoint
    Run.create(TrainConfig.from_dict(trial))
    assert holds_run(tmp_path / "t") and not any((tmp_path / "t").glob("checkpoint-*.pt"))
    with pytest.raises(ValueError, match="already holds a run"):  # a plain start refuses
        Run.create(TrainConfig.from_dict(trial))
    with pytest.raises(ValueError, match=r"holds another run \(there vs here: seed: 1 vs 2\)"):
        sweep.open_run(TrainConfig.from_dict({**trial, "seed": 2}))  # never another run's
    assert sweep.open_run(TrainConfig.from_dict(trial)).train()["final"] == finished["final"]


def test_local_backend_runs_donors_before_zero_shot_and_reruns_as_a_no_op(tmp_path, capsys):
    args = ["--tasks", "prune-still", "append-still", "--methods", "sarl-js", "zero-shot-js",
            "--betas", "0.01", "--seeds", "0", "--backend", "local", "--workers", "2",
            "--donors", "grid", "--out", str(tmp_path)] + [f"--set={k}={json.dumps(v)}" for k, v in TINY.items()
                                        if k != "steps"] + ["--steps", "16"]  # fmt: skip
    assert sweep.main(args) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["append-still-sarl-js-b0.01-l0-s0", "append-still-zero-shot-js-b0.005-l0-s0",
                    "prune-still-sarl-js-b0.01-l0-s0", "prune-still-zero-shot-js-b0.005-l0-s0"]  # fmt: skip
    zs = json.loads((tmp_path / "runs" / runs[3] / "config.json").read_text())
    assert zs["safe_agent"].endswith("append-still-sarl-js-b0.01-l0-s0/checkpoint-16.pt")
    table = (tmp_path / "results.csv").read_text()
    assert "sarl-js zero-shot" in table
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("result.json")}
    assert len(stamps) == 4
    assert sweep.main(args) == 0  # the same command again: every trial is skipped
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


def test_local_backend_runs_a_zero_shot_trial_on_a_shipped_safe_agent(tmp_path):
    from sarl_marl.trainers.checkpoint import load_checkpoint
    from sarl_marl.trainers.pretrained import SHIPPED_DIR, describe, resolve_safe_agent
    from sarl_marl.trainers.sarl import safe_agent_state

    args = ["--tasks", "append-still", "--methods", "zero-shot-js", "--seeds", "0",
            "--backend", "local", "--out", str(tmp_path / "sweep")] + [
            f"--set={k}={json.dumps(v)}" for k, v in TINY.items()]  # fmt: skip
    assert sweep.main(args) == 0
    run = tmp_path / "sweep" / "runs" / "append-still-zero-shot-js-b0.005-l0-s0"
    assert json.loads((run / "config.json").read_text())["safe_agent"] == "prune-still"
    # the run used (and recorded) the shipped file, and kept its safe agent frozen
    used = json.loads((run / "run.json").read_text())["safe_agent"]
    assert used["path"] == str(resolve_safe_agent("prune-still"))
    assert used["path"].startswith(str(SHIPPED_DIR))
    assert used["sha256"] == describe("prune-still")["sha256"]
    saved = load_checkpoint(run / "checkpoint-16.pt")["agents"]["safe"]["policy"]
    shipped = safe_agent_state("prune-still")["policy"]
    assert saved.keys() == shipped.keys()
    assert all(saved[k].equal(v) for k, v in shipped.items())
