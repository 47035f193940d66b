"""tools/publish_sweep.py: small files only, tables from the finished trials, and the CPU
time of every finished trial that has its timing, on a rerun from the published copies too."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import publish_sweep  # noqa: E402

from sarl_marl import sweep  # noqa: E402

TINY = {"steps": 16, "envs": 2, "steps_per_env": 8, "eval_levels": 1, "eval_every": 16,
        "tensorboard": False, "progress": False, "dense_width": 32}  # fmt: skip


def test_publish_copies_small_files_and_counts_cpu_time_across_fresh_machines(tmp_path):
    sweep_dir, results = tmp_path / "sweep", tmp_path / "results"
    args = ["--tasks", "prune-still", "--methods", "ppo", "--seeds", "0", "1", "--backend",
            "local", "--out", str(sweep_dir)] + [f"--set={k}={json.dumps(v)}"
                                                 for k, v in TINY.items()]  # fmt: skip
    assert sweep.main(args) == 0
    names = ["prune-still-ppo-b0-l0-s0", "prune-still-ppo-b0-l0-s1"]
    # an unfinished trial beside them: listed, never published
    (sweep_dir / "runs" / "prune-still-ppo-b0-l0-s2").mkdir()
    status = publish_sweep.publish(sweep_dir, results)
    assert status["finished"] == names and status["unfinished"] == ["prune-still-ppo-b0-l0-s2"]
    walls = [publish_sweep.wall_seconds(sweep_dir / "runs" / n) for n in names]
    assert all(w > 0 for w in walls) and status["untimed"] == []
    assert status["cpu_seconds_finished"] == round(sum(walls), 1)
    for name in names:
        published = {p.name for p in (results / "runs" / name).iterdir()}
        assert published == set(publish_sweep.SMALL_FILES) - {"aup.json"}
    assert not list(results.rglob("*.pt"))
    assert "ppo" in (results / "results.md").read_text()
    assert json.loads((results / "status.json").read_text()) == status

    # a fresh machine: the sweep folder rebuilt from the published copies, one of them
    # published before timing.csv was (its time is then unknown, and said so)
    fresh = tmp_path / "fresh"
    (fresh / "runs").mkdir(parents=True)
    for name in names:
        src, dst = results / "runs" / name, fresh / "runs" / name
        dst.mkdir()
        for f in src.iterdir():
            (dst / f.name).write_bytes(f.read_bytes())
    (fresh / "runs" / names[1] / "timing.csv").unlink()
    (results / "runs" / names[1] / "timing.csv").unlink()
    again = publish_sweep.publish(fresh, results)
    assert again["finished"] == names and again["untimed"] == [names[1]]
    assert again["cpu_seconds_finished"] == round(walls[0], 1)


def test_partial_publishes_unfinished_curves_and_never_shortens_them(tmp_path):
    sweep_dir, results = tmp_path / "sweep", tmp_path / "results"
    args = ["--tasks", "prune-still", "--methods", "ppo", "--seeds", "0", "--backend",
            "local", "--out", str(sweep_dir)] + [f"--set={k}={json.dumps(v)}"
                                                 for k, v in TINY.items()]  # fmt: skip
    assert sweep.main(args) == 0
    run = sweep_dir / "runs" / "prune-still-ppo-b0-l0-s0"
    assert publish_sweep.evaluated_to(run) == 16
    # the same trial as if cut at its first evaluation: an unfinished trial
    (run / "result.json").unlink()
    evaluations = json.loads((run / "evaluations.json").read_text())
    full = dict(evaluations)
    evaluations["evaluations"] = evaluations["evaluations"][:1]
    (run / "evaluations.json").write_text(json.dumps(evaluations))

    status = publish_sweep.publish(sweep_dir, results)  # without --partial: nothing of it
    assert status["unfinished"] == [run.name] and "partial" not in status
    assert not (results / "runs" / run.name).exists()

    status = publish_sweep.publish(sweep_dir, results, partial=True)
    published = results / "runs" / run.name
    assert status["partial"] == {run.name: 0} and status["finished"] == []
    assert {p.name for p in published.iterdir()} == set(publish_sweep.PARTIAL_FILES)
    assert f"| {run.name} | 0 |" in (results / "partial.md").read_text()
    assert (results / "figure.png").is_file() and not (results / "results.md").exists()

    # further on: the published curve grows
    (run / "evaluations.json").write_text(json.dumps(full))
    assert publish_sweep.publish(sweep_dir, results, partial=True)["partial"] == {run.name: 16}
    # restarted from its seed on a fresh machine: the longer published curve stays
    (run / "evaluations.json").write_text(json.dumps(evaluations))
    assert publish_sweep.publish(sweep_dir, results, partial=True)["partial"] == {run.name: 16}
    assert publish_sweep.evaluated_to(published) == 16
