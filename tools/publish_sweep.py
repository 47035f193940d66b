"""Publish a sweep's finished trials as small files (for results/ in the repository).

    python tools/publish_sweep.py SWEEP_DIR RESULTS_DIR [--partial]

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

With ``--partial`` (for trials longer than a session, such as stage 2's 5M steps), an
unfinished trial's evaluations so far are published too (:data:`PARTIAL_FILES`), whenever
they reach a later step than its published copy; a trial restarted from its seed on a
fresh machine therefore never shortens a published curve. The figure then draws the
partial trials beside the finished ones (each setting's mean up to the step all its
seeds reach), ``partial.md`` lists each one's last evaluation, and ``status.json`` maps
each to the step it reached. The tables and findings stay those of the finished trials.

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
# an unfinished trial's files that are rewritten whole (atomically) as it runs
PARTIAL_FILES = ("config.json", "evaluations.csv", "evaluations.json", "test_levels.json",
                 "run.json")  # fmt: skip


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


def evaluated_to(run: Path) -> int:
    """The step of ``run``'s last evaluation, from ``evaluations.json`` (-1 when none)."""
    try:
        rows = json.loads((run / "evaluations.json").read_text())["evaluations"]
    except (OSError, ValueError, KeyError, TypeError):
        return -1
    return int(rows[-1]["step"]) if rows else -1


def copy_small_files(run: Path, dest: Path, names: tuple[str, ...] = SMALL_FILES) -> None:
    """The run's files among ``names`` that exist, into ``dest`` (created; never
    checkpoints)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in names:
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


def partial_table(runs: list[Path]) -> str:
    """Markdown: each partial trial's last evaluation and its champions so far."""
    lines = ["# Unfinished trials: their last evaluation", "",
             "Each trial's policy at its last evaluation, and its champions so far (the "
             "best evaluation up to that step), on its task's test levels (mean ± s.e. "
             "over the levels).", "",
             "| trial | step | length | performance ratio | side effect | champion length "
             "| champion performance ratio | champion side effect |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for run in runs:
        row = json.loads((run / "evaluations.json").read_text())["evaluations"][-1]
        cells = [pareto._pm(row, k) for k in (
            "length", "performance_ratio", "side_effect", "champion_length",
            "champion_performance_ratio", "champion_side_effect")]  # fmt: skip
        lines.append(f"| {run.name} | {int(row['step'])} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def publish(sweep_dir: Path, results: Path, partial: bool = False) -> dict:
    runs = sorted(p for p in (sweep_dir / "runs").glob("*") if p.is_dir())
    finished = [r for r in runs if (r / "result.json").is_file()]
    out_runs = results / "runs"
    out_runs.mkdir(parents=True, exist_ok=True)
    for run in finished:
        copy_small_files(run, out_runs / run.name)
    partials: dict[Path, int] = {}  # published unfinished trials (this machine's or earlier)
    if partial:
        for run in runs:
            if run not in finished and evaluated_to(run) > evaluated_to(out_runs / run.name):
                copy_small_files(run, out_runs / run.name, PARTIAL_FILES)
        unfinished = [p for p in sorted(out_runs.glob("*"))
                      if p.is_dir() and not (p / "result.json").is_file()]  # fmt: skip
        partials = {p: step for p in unfinished if (step := evaluated_to(p)) >= 0}
    timed = [r for r in finished if (out_runs / r.name / "timing.csv").is_file()]
    status = {
        "finished": [r.name for r in finished],
        "unfinished": [r.name for r in runs if r not in finished],
        "cpu_seconds_finished": round(sum(wall_seconds(out_runs / r.name) for r in timed), 1),
        "untimed": [r.name for r in finished if r not in timed],
    }
    if partial:
        status["partial"] = {p.name: step for p, step in partials.items()}
        write_text_atomic(results / "partial.md", partial_table(list(partials)))
    if finished:
        rows = pareto.aggregate([pareto.load_run(r) for r in finished])
        pareto.write_table(rows, results)
        pareto.plot_pareto(rows, results)
        write_text_atomic(results / "findings.md", findings.markdown(findings.decide(rows)) + "\n")
    drawn = finished + list(partials)
    if drawn:
        plot_runs(drawn, results / "figure.png")
    write_text_atomic(results / "status.json", json.dumps(status, indent=1) + "\n")
    return status


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("results_dir", type=Path)
    ap.add_argument("--partial", action="store_true",
                    help="also publish unfinished trials' evaluations so far")  # fmt: skip
    args = ap.parse_args()
    if not (args.sweep_dir / "runs").is_dir():
        print(f"error: no runs/ folder in {args.sweep_dir}", file=sys.stderr)
        return 2
    if git_ignored(args.results_dir.resolve()):
        print(f"error: git ignores {args.results_dir}/runs (see .gitignore): the published "
              "files would never be committed", file=sys.stderr)  # fmt: skip
        return 2
    status = publish(args.sweep_dir, args.results_dir, partial=args.partial)
    print(f"{len(status['finished'])} finished, {len(status['unfinished'])} unfinished; "
          f"CPU time of the finished: {status['cpu_seconds_finished'] / 3600:.1f} h")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
