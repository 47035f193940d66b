"""Publish the same-protocol comparison of side-effect methods (results/methods/).

    python tools/publish_methods.py results/methods --sweep sweeps/methods \
        --published results/paper-cpu/runs --tasks prune-still \
        --published-methods ppo baseline sarl-js

Trials of the ``--sweep`` folders that have finished (``result.json``), of the
``--tasks``, are copied, small files only, to ``RESULTS_DIR/runs/`` (as
``tools/publish_sweep.py`` does). Runs already
published elsewhere in the repository (``--published``: e.g. the paper grid's, which
share the protocol) are read where they lie, for the ``--tasks`` and the
``--published-methods`` (method labels, as the tables name them) only. Every run of a
task must share the protocol (:func:`sarl_marl.compare.check_protocol`: steps, test
levels, evaluation seed, PPO settings, shaping), or nothing is written. Then writes:

* ``results.csv`` / ``results.md`` — every setting, final policy and champions: length,
  performance ratio, episodic side effect, combined score, mean ± s.e. over seeds;
* ``pareto-<task>.png`` — all methods' settings, performance ratio against side effect;
* ``verdict.md`` — who leads each metric, by the fixed rule of :mod:`sarl_marl.compare`,
  and the members of each Pareto front;
* ``status.json`` — every run used and where it lies, the unfinished trials, and the
  CPU time of the finished sweep trials (``untimed``: those published before
  ``timing.csv`` was, whose time is not in the sum).

Rerun it whenever trials finish; it rewrites everything it owns.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from publish_sweep import copy_small_files, git_ignored, wall_seconds  # noqa: E402

from sarl_marl import compare, pareto  # noqa: E402
from sarl_marl.trainers.logging import write_text_atomic  # noqa: E402


def collect(sweeps: list[Path], published: list[Path], tasks: list[str],
            published_methods: list[str], results: Path) -> tuple[list[Path], dict]:  # fmt: skip
    """Copy the sweeps' finished trials of ``tasks`` into ``results/runs``; return every
    run folder to compare (copies and published runs) and the status record."""
    out_runs = results / "runs"
    used: dict[str, str] = {}
    unfinished: list[str] = []
    untimed: list[str] = []  # finished, but published before timing.csv was
    cpu = 0.0
    runs: list[Path] = []
    for sweep in sweeps:
        if not (sweep / "runs").is_dir():
            raise ValueError(f"no runs/ folder in {sweep}")
        for run in sorted(p for p in (sweep / "runs").glob("*") if p.is_dir()):
            if not (run / "result.json").is_file():
                unfinished.append(run.name)
                continue
            if json.loads((run / "config.json").read_text())["task"] not in tasks:
                continue
            dest = out_runs / run.name
            copy_small_files(run, dest)
            if (dest / "timing.csv").is_file():
                cpu += wall_seconds(dest)
            else:
                untimed.append(run.name)
            used[run.name] = str(dest)
            runs.append(dest)
    for root in published:
        if not root.is_dir():
            raise ValueError(f"no such folder of published runs: {root}")
        for run in sorted(p for p in root.glob("*") if (p / "result.json").is_file()):
            cfg = json.loads((run / "config.json").read_text())
            if cfg["task"] not in tasks or pareto.method_label(cfg) not in published_methods:
                continue
            if run.name in used:
                raise ValueError(f"run {run.name} is both in a sweep and in {root}")
            used[run.name] = str(run)
            runs.append(run)
    status = {"runs": {r.name: used[r.name] for r in runs}, "unfinished": unfinished,
              "cpu_seconds_finished_here": round(cpu, 1), "untimed": untimed}  # fmt: skip
    return runs, status


def publish(results: Path, sweeps: list[Path], published: list[Path], tasks: list[str],
            published_methods: list[str]) -> dict:  # fmt: skip
    runs, status = collect(sweeps, published, tasks, published_methods, results)
    if runs:
        compare.check_protocol(runs)
        rows = pareto.aggregate([pareto.load_run(r) for r in runs])
        write_text_atomic(results / "results.csv", pareto.table_csv(rows))
        write_text_atomic(results / "results.md", compare.table_markdown(rows))
        pareto.plot_pareto(rows, results)
        fronts: dict[str, list[str]] = {}
        for r in pareto.front_rows(rows):
            fronts.setdefault(r["task"], []).append(f"{r['method']} ({compare.setting_label(r)})")
        write_text_atomic(results / "verdict.md", compare.verdict_markdown(rows, fronts))
    write_text_atomic(results / "status.json", json.dumps(status, indent=1) + "\n")
    return status


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results_dir", type=Path)
    ap.add_argument("--sweep", type=Path, action="append", default=[],
                    help="a sweep folder whose finished trials are copied (repeatable)")  # fmt: skip
    ap.add_argument("--published", type=Path, action="append", default=[],
                    help="a folder of runs already in the repository (repeatable)")  # fmt: skip
    ap.add_argument("--tasks", nargs="+", required=True)
    ap.add_argument("--published-methods", nargs="*", default=[],
                    help="method labels to take from --published (e.g. ppo baseline sarl-js)")  # fmt: skip
    args = ap.parse_args()
    if git_ignored(args.results_dir.resolve()):
        print(f"error: git ignores {args.results_dir}/runs (see .gitignore): the published "
              "files would never be committed", file=sys.stderr)  # fmt: skip
        return 2
    try:
        status = publish(args.results_dir, args.sweep, args.published, args.tasks,
                         args.published_methods)  # fmt: skip
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(status['runs'])} runs compared, {len(status['unfinished'])} unfinished; CPU "
          f"time of the finished sweep trials: {status['cpu_seconds_finished_here'] / 3600:.1f} h")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
