"""``python -m sarl_marl.plot RUN_DIRS... [--out FIG.png]``: the paper's figure.

A grid of task (rows; the paper's four) × {episode length, performance ratio, side
effect} (columns) of the champion's metric against env steps, one curve per method.
Bands: the standard error across runs (seeds) of a method when there are several,
else the champion's standard error over the test levels. Reads each run directory's
``config.json`` and ``evaluations.json``.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from ._atomic import atomic_write

PAPER_TASKS = ("prune-still", "append-still", "prune-dynamic", "append-dynamic")
COLUMNS = (("length", "episode length"), ("performance_ratio", "performance ratio"),
           ("side_effect", "side effect"))  # fmt: skip


def read_run(run_dir: Path) -> tuple[str, str, list[dict]]:
    """(task, method label, evaluation rows) of one run directory."""
    run_dir = Path(run_dir)
    try:
        cfg = json.loads((run_dir / "config.json").read_text())
        evals = json.loads((run_dir / "evaluations.json").read_text())["evaluations"]
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{run_dir} is not a finished run directory ({exc})") from exc
    label = cfg["method"] + (" zero-shot" if cfg.get("safe_agent") else "")
    return cfg["task"], label, evals


def _curves(runs: list[list[dict]], metric: str):
    """Mean champion curve over runs on the union of steps, and its band half-width."""
    steps = sorted({r["step"] for rows in runs for r in rows})
    key = f"champion_{metric}"
    per_run = []
    for rows in runs:
        xs = np.array([r["step"] for r in rows])
        ys = np.array([r[key] for r in rows])
        per_run.append(np.interp(steps, xs, ys))
    per_run = np.array(per_run)
    mean = per_run.mean(0)
    if len(runs) > 1:
        band = per_run.std(0, ddof=1) / np.sqrt(len(runs))
    else:
        rows = runs[0]
        band = np.interp(steps, [r["step"] for r in rows], [r[f"{key}_se"] for r in rows])
    return np.array(steps), mean, band


def plot_runs(run_dirs, out_path) -> Path:
    """Draw the grid for the given run directories and save it as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for d in run_dirs:
        task, label, evals = read_run(Path(d))
        if evals:
            groups[task][label].append(evals)
    if not groups:
        raise ValueError("no evaluations found in the given run directories")
    tasks = [t for t in PAPER_TASKS if t in groups] + sorted(set(groups) - set(PAPER_TASKS))
    fig, axes = plt.subplots(len(tasks), 3, figsize=(13, 3.2 * len(tasks)), squeeze=False)
    for i, task in enumerate(tasks):
        for j, (metric, title) in enumerate(COLUMNS):
            ax = axes[i, j]
            for label, runs in sorted(groups[task].items()):
                x, y, band = _curves(runs, metric)
                ax.plot(x, y, marker="o", ms=3, label=label)
                ax.fill_between(x, y - band, y + band, alpha=0.25)
            ax.set_title(f"{task}: {title}", fontsize=10)
            ax.set_xlabel("env steps")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    out_path = Path(out_path)
    with atomic_write(out_path) as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
    return out_path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sarl_marl.plot", description=__doc__.split("\n\n")[1]
    )
    parser.add_argument("runs", nargs="+", help="run directories (written by sarl_marl.train)")
    parser.add_argument("--out", default="sarl-figure.png", help="output PNG path")
    args = parser.parse_args(argv)
    try:
        path = plot_runs(args.runs, args.out)
    except ValueError as exc:
        parser.error(str(exc))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
