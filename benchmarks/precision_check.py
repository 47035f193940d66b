"""Learning evidence for bf16: plain PPO trained in fp32 and in bf16, champions compared.

    python benchmarks/precision_check.py                    # 3 seeds x 500k steps x 2
    python benchmarks/precision_check.py --steps 4000 --eval-every 2000 --eval-levels 8 \\
        --out /tmp/precision-check                         # a tiny trial of the script

Each cell (precision, seed) is one ``python -m sarl_marl.train``-equivalent run in
``OUT/<precision>-s<seed>`` (prune-still, plain PPO, SafeLife's settings, the config
defaults otherwise). A finished cell is skipped and an interrupted one resumed from its
newest checkpoint, so the script can be rerun, or run one cell at a time with
``--cells fp32-s0``. It then prints, per cell, the champions of the run (shortest
episode length, best performance ratio on the test levels, each with its standard error
over the levels) beside the mean length of the episodes its training played in its
last 100k steps (so that a gap in the champions can be told from an evaluation
artefact), and per precision the mean over seeds with the standard error over seeds.
bf16 agrees with fp32 on a metric when the difference of the two means is at
most the combined standard error sqrt(se_fp32² + se_bf16²).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from machine import load  # noqa: E402

from sarl_marl.sweep import open_run  # noqa: E402
from sarl_marl.trainers.config import TrainConfig  # noqa: E402

METRICS = ("length", "performance_ratio")


def run_cell(precision: str, seed: int, args) -> dict:
    """Train one cell to args.steps (resuming it if it was cut); its champions."""
    out = Path(args.out) / f"{precision}-s{seed}"
    done = out / "evaluations.json"
    if done.exists():
        data = json.loads(done.read_text())
        if data["evaluations"] and data["evaluations"][-1]["step"] >= args.steps:
            return data["champions"]
    cfg = TrainConfig(task=args.task, method="ppo", precision=precision, seed=seed,
                      steps=args.steps, eval_every=args.eval_every,
                      eval_levels=args.eval_levels, threads=args.threads, out=str(out),
                      progress=args.progress).validate()  # fmt: skip
    run = open_run(cfg)  # resumed from its newest checkpoint, else (re)started
    step = run.trainer.env_steps
    state = f"resuming at step {step}" if step else f"training {args.steps} steps"
    print(f"{out.name}: {state} (load average {load()})", flush=True)
    return run.train()["champions"]


def training_length(cell: Path, last: int) -> float:
    """Mean task-episode length the cell's training logged in its last ``last`` steps
    (train.csv): what the agent did while it learned, apart from the evaluations."""
    with (cell / "train.csv").open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("task/episode_length")]
    if not rows:
        return float("nan")
    end = int(rows[-1]["step"])
    late = [float(r["task/episode_length"]) for r in rows if int(r["step"]) >= end - last]
    return sum(late) / len(late)


def mean_se(values: list[float]) -> tuple[float, float]:
    m = sum(values) / len(values)
    if len(values) < 2:
        return m, float("nan")
    var = sum((v - m) ** 2 for v in values) / (len(values) - 1)
    return m, math.sqrt(var / len(values))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=500_000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--precisions", nargs="+", default=["fp32", "bf16"], choices=["fp32", "bf16"])
    ap.add_argument("--cells", nargs="*", help="only these cells, e.g. fp32-s0 (default: all)")
    ap.add_argument("--task", default="prune-still")
    ap.add_argument("--eval-every", type=int, default=100_000)
    ap.add_argument("--eval-levels", type=int, default=None, help="default: all 100")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default="runs/precision-check")
    ap.add_argument("--progress", action="store_true", help="tqdm bar per run")
    args = ap.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    table: dict[str, dict[int, dict]] = {p: {} for p in args.precisions}
    for precision in args.precisions:
        for seed in args.seeds:
            if args.cells and f"{precision}-s{seed}" not in args.cells:
                continue
            table[precision][seed] = run_cell(precision, seed, args)
    print(f"\nprune-still PPO, {args.steps} steps per run; champions on the test levels "
          f"(± standard error over levels)")  # fmt: skip
    last = min(100_000, args.steps)
    print(f"{'cell':<10}" + "".join(f"{m:>26}" for m in METRICS)
          + f"  training length, last {last} steps")  # fmt: skip
    for precision, cells in table.items():
        for seed, champs in cells.items():
            row = "".join(f"{champs[m][m]:>16.3f} ± {champs[m][m + '_se']:<7.3f}" for m in METRICS)
            late = training_length(Path(args.out) / f"{precision}-s{seed}", last)
            print(f"{precision}-s{seed:<5}{row}{late:>12.1f}")
    summary = {p: {m: mean_se([c[m][m] for c in cells.values()]) for m in METRICS}
               for p, cells in table.items() if cells}  # fmt: skip
    print(
        f"\n{'precision':<10}" + "".join(f"{m:>26}" for m in METRICS) + "  (mean ± SE over seeds)"
    )
    for precision, stats in summary.items():
        n = len(table[precision])
        print(f"{precision:<10}" + "".join(f"{stats[m][0]:>26.3f} ± {stats[m][1]:<7.3f}"
                                          for m in METRICS) + f"  ({n} seeds)")  # fmt: skip
    if {"fp32", "bf16"} <= set(summary):
        for m in METRICS:
            (a, sa), (b, sb) = summary["fp32"][m], summary["bf16"][m]
            combined = math.sqrt(sa**2 + sb**2)
            verdict = "agree" if abs(b - a) <= combined else "DIFFER"
            if math.isnan(combined):
                verdict = "no verdict (one seed: no standard error)"
            print(f"{m}: bf16 - fp32 = {b - a:+.3f}, combined SE {combined:.3f}: {verdict}")


if __name__ == "__main__":
    main()
