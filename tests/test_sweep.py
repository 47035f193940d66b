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
    assert "| prune-still | sarl-js | 0.02 | 0 | 1 |" in md
    assert "| prune-still | baseline | 0 | 0.5 | 1 |" in md
    png = tmp_path / "pareto-prune-still.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.image import imread

    assert imread(png).shape[:2] == (450, 600)
    # aggregation alone (no Ray) reproduces the same table
    (tmp_path / "results.csv").unlink()
    assert sweep.main(["--out", str(tmp_path), "--aggregate-only"]) == 0
    with open(tmp_path / "results.csv") as fh:
        assert list(csv.DictReader(fh)) == table
