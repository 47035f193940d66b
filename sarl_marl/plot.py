"""``python -m sarl_marl.plot RUN_DIRS... [--out FIG.png]``: the paper's figure.

A grid of task (rows; the paper's four) × {episode length, performance ratio, side
effect} (columns) of the champion's metric against env steps, one curve per method,
each method with one colour and line style in every panel (zero-shot: dashed; ppo-lag's
PID multiplier and aup-proj: dash-dotted) and a figure-level legend. Bands: the
standard error across runs (seeds) of a method when there are several, else the
champion's standard error over the test levels; a caption under the grid says which.
Reads each run directory's ``config.json`` and ``evaluations.json``.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import atomic_write
from .pareto import method_label

PAPER_TASKS = ("prune-still", "append-still", "prune-dynamic", "append-dynamic")
COLUMNS = (("length", "episode length (lower is better)"),
           ("performance_ratio", "performance ratio (higher is better)"),
           ("side_effect", "episodic side effect (lower is better)"))  # fmt: skip
#: one colour and line style per method, the same in every panel and every figure
METHOD_STYLES = {
    "ppo": ("#7f7f7f", "-"),
    "baseline": ("#1f77b4", "-"),
    "baseline inaction": ("#17becf", "-"),
    "ppo-lag": ("#d62728", "-"),
    "ppo-lag pid": ("#d62728", "-."),
    "aup": ("#e377c2", "-"),
    "aup-proj": ("#e377c2", "-."),
    "sarl-js": ("#ff7f0e", "-"),
    "sarl-wd": ("#2ca02c", "-"),
    "sarl-kl": ("#9467bd", "-"),
    "sarl-tv": ("#8c564b", "-"),
    "sarl-js zero-shot": ("#ff7f0e", "--"),
    "sarl-wd zero-shot": ("#2ca02c", "--"),
    "sarl-kl zero-shot": ("#9467bd", "--"),
    "sarl-tv zero-shot": ("#8c564b", "--"),
}
_SPARE_COLOURS = ("#bcbd22", "#000080", "#800000", "#000000")


def method_styles(labels) -> dict[str, tuple[str, str]]:
    """Colour and line style of each method label: fixed for known methods, the spare
    colours in sorted order for others (so a figure never gives two methods one style)."""
    out, spare = {}, iter(_SPARE_COLOURS * 4)
    for label in sorted(set(labels), key=lambda m: (m not in METHOD_STYLES, m)):
        out[label] = METHOD_STYLES.get(label) or (next(spare), ":")
    return out


def read_run(run_dir: Path) -> tuple[str, str, dict]:
    """(task, method label, evaluations.json contents) of one run directory."""
    run_dir = Path(run_dir)
    try:
        cfg = json.loads((run_dir / "config.json").read_text())
        data = json.loads((run_dir / "evaluations.json").read_text())
        if "evaluations" not in data:
            raise KeyError("evaluations")
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{run_dir} is not a finished run directory ({exc})") from exc
    return cfg["task"], method_label(cfg), data


def _curves(runs: list[list[dict]], key: str):
    """Mean curve of ``key`` over runs on the union of their steps up to the last step
    that every run reaches (a run cut short is never extended flat), and its band
    half-width: the s.e. over runs when there are several, else the single run's own s.e.
    over the test levels."""
    end = min(rows[-1]["step"] for rows in runs)
    steps = sorted({r["step"] for rows in runs for r in rows if r["step"] <= end})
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


def plot_runs(run_dirs, out_path, current: bool = False) -> Path:
    """Draw the grid for the given run directories and save it as a PNG.

    Solid (or dashed, zero-shot) lines: the best-so-far champion of each metric; with
    ``current`` also thin dotted lines of the policy evaluated at each point; a black
    dashed line: the random agent on the same levels, where the runs recorded it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    random_ref: dict[str, dict] = {}
    levels = set()
    for d in run_dirs:
        task, label, data = read_run(Path(d))
        if data["evaluations"]:
            groups[task][label].append(data["evaluations"])
            levels.add(int(data["evaluations"][0].get("levels", 0)))
        if data.get("reference", {}).get("random"):
            random_ref[task] = data["reference"]["random"]
    if not groups:
        raise ValueError("no evaluations found in the given run directories")
    styles = method_styles(label for g in groups.values() for label in g)
    seeds = {len(runs) for g in groups.values() for runs in g.values()}
    tasks = [t for t in PAPER_TASKS if t in groups] + sorted(set(groups) - set(PAPER_TASKS))
    fig, axes = plt.subplots(len(tasks), 3, figsize=(13, 3.2 * len(tasks) + 0.9), squeeze=False)
    for i, task in enumerate(tasks):
        for j, (metric, title) in enumerate(COLUMNS):
            ax = axes[i, j]
            for label, runs in sorted(groups[task].items()):
                colour, style = styles[label]
                x, y, band = _curves(runs, f"champion_{metric}")
                ax.plot(x, y, style, color=colour, marker="o", ms=3, label=label)
                ax.fill_between(x, y - band, y + band, color=colour, alpha=0.2, lw=0)
                if current:
                    x, y, _ = _curves(runs, metric)
                    ax.plot(x, y, ":", color=colour, lw=1, label=f"_current {label}")
            if task in random_ref and metric in random_ref[task]:
                ax.axhline(random_ref[task][metric], color="black", ls="--", lw=1,
                           label="random agent")  # fmt: skip
            ax.set_title(task, fontsize=10)
            ax.set_xlabel("task-agent env steps")
            ax.set_ylabel(title, fontsize=9)
    handles: dict[str, Any] = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    if current:
        from matplotlib.lines import Line2D

        handles["current policy (dotted, method's colour)"] = Line2D([], [], color="grey", ls=":")
    fig.legend(handles.values(), handles.keys(), loc="upper center", ncol=min(len(handles), 5),
               fontsize=9, frameon=False)  # fmt: skip
    n_levels = ", ".join(str(n) for n in sorted(levels))
    over = (f"standard error over seeds ({', '.join(str(n) for n in sorted(seeds))} runs per method)"
            if seeds != {1} else "standard error over the test levels (one run per method)")  # fmt: skip
    fig.text(0.5, 0.005, f"Lines: best-so-far champion of each metric, evaluated on {n_levels} "
             f"fixed test levels{'; dotted: the current policy' if current else ''}. Bands: "
             f"{over}.", ha="center", va="bottom", fontsize=8)  # fmt: skip
    top = 1 - 0.55 / fig.get_figheight()
    fig.tight_layout(rect=(0, 0.35 / fig.get_figheight(), 1, top))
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
    parser.add_argument("--current", action="store_true",
                        help="also draw the policy evaluated at each point, not only champions")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        path = plot_runs(args.runs, args.out, current=args.current)
    except ValueError as exc:
        parser.error(str(exc))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
