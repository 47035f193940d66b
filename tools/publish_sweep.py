"""Publish a sweep's finished trials as small files (for results/ in the repository).

    python tools/publish_sweep.py SWEEP_DIR RESULTS_DIR

For every trial folder under ``SWEEP_DIR/runs`` that holds ``result.json`` (finished),
copies ``config.json``, ``evaluations.csv`` / ``.json``, ``test_levels.json``,
``run.json``, ``result.json``, ``timing.csv`` and an AUP run's ``aup.json`` to
``RESULTS_DIR/runs/<trial>/`` (never checkpoints). Then writes, from the finished trials only:

* ``results.csv`` / ``results.md`` — champion and final metrics, mean ± s.e. over seeds,
  one row per (task, method, β, λ) (:mod:`sarl_marl.pareto`);
* ``figure.png`` — the paper's task × metric grid of champion curves
  (:func:`sarl_marl.plot.plot_runs`);
* ``pareto-<task>.png`` — performance ratio against episodic side effect over β and λ;
* ``findings.md`` — the paper's four findings, each decided by the fixed rules of
  :mod:`sarl_marl.findings` (pending until its settings have all their seeds);
* ``status.json`` — finished and unfinished trials, and the CPU time of the finished ones
  (the sum of their training processes' wall time, from ``timing.csv``, the sweep's or
  the published copy); ``untimed`` lists finished trials with neither (published before
  ``timing.csv`` was), whose time is not in the sum.

Rerun it whenever trials finish; it rewrites everything it owns.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sarl_marl import findings, pareto  # noqa: E402
from sarl_marl.plot import plot_runs  # noqa: E402
from sarl_marl.trainers.logging import write_text_atomic  # noqa: E402

SMALL_FILES = ("config.json", "evaluations.csv", "evaluations.json", "test_levels.json",
               "run.json", "result.json", "timing.csv", "aup.json")  # fmt: skip


def wall_seconds(run: Path) -> float:
    """Wall time of a run's training processes: the last ``time/wall`` of each segment
    of ``timing.csv`` (``train.csv`` in runs from before the split; a resume starts a new
    segment at 0)."""
    path = run / "timing.csv"
    if not path.is_file():
        path = run / "train.csv"
    if not path.is_file():
        return 0.0
    total, last = 0.0, 0.0
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            value = row.get("time/wall") or ""
            if not value:
                continue
            wall = float(value)
            if wall < last:  # a new process
                total += last
            last = wall
    return total + last


def copy_small_files(run: Path, dest: Path) -> None:
    """The run's :data:`SMALL_FILES` that exist, into ``dest`` (created; never checkpoints)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in SMALL_FILES:
        if (run / name).is_file():
            shutil.copyfile(run / name, dest / name)


def git_ignored(path: Path) -> bool:
    """Whether git would ignore files under ``path`` (False outside a git checkout)."""
    import subprocess

    probe = path / "runs" / "trial" / "config.json"
    try:
        done = subprocess.run(["git", "check-ignore", "-q", str(probe)], cwd=path.parent
                              if path.parent.is_dir() else None, capture_output=True)  # fmt: skip
    except OSError:
        return False
    return done.returncode == 0


def publish(sweep_dir: Path, results: Path) -> dict:
    runs = sorted(p for p in (sweep_dir / "runs").glob("*") if p.is_dir())
    finished = [r for r in runs if (r / "result.json").is_file()]
    out_runs = results / "runs"
    out_runs.mkdir(parents=True, exist_ok=True)
    for run in finished:
        copy_small_files(run, out_runs / run.name)
    timed = [r for r in finished if (out_runs / r.name / "timing.csv").is_file()]
    status = {
        "finished": [r.name for r in finished],
        "unfinished": [r.name for r in runs if r not in finished],
        "cpu_seconds_finished": round(sum(wall_seconds(out_runs / r.name) for r in timed), 1),
        "untimed": [r.name for r in finished if r not in timed],
    }
    if finished:
        rows = pareto.aggregate([pareto.load_run(r) for r in finished])
        pareto.write_table(rows, results)
        pareto.plot_pareto(rows, results)
        plot_runs(finished, results / "figure.png")
        write_text_atomic(results / "findings.md", findings.markdown(findings.decide(rows)) + "\n")
    write_text_atomic(results / "status.json", json.dumps(status, indent=1) + "\n")
    return status


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("results_dir", type=Path)
    args = ap.parse_args()
    if not (args.sweep_dir / "runs").is_dir():
        print(f"error: no runs/ folder in {args.sweep_dir}", file=sys.stderr)
        return 2
    if git_ignored(args.results_dir.resolve()):
        print(f"error: git ignores {args.results_dir}/runs (see .gitignore): the published "
              "files would never be committed", file=sys.stderr)  # fmt: skip
        return 2
    status = publish(args.sweep_dir, args.results_dir)
    print(f"{len(status['finished'])} finished, {len(status['unfinished'])} unfinished; "
          f"CPU time of the finished: {status['cpu_seconds_finished'] / 3600:.1f} h")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
