"""How many cells a policy changes per episode: SafeLife's impact count on test levels.

    python tools/impact_count.py RUN_OR_CHECKPOINT --levels prune-still [--limit 20]
        [--champion performance_ratio] [--baseline starting-state]

The impact count is the number of cells that differ from the baseline board at the end
of the episode, under SafeLife's mask (rules spec §6.6): what the reward-penalty baseline
charges λ per cell for and what ppo-lag's episode cost sums. It shows what a cost limit
leaves room for: a policy that does the task changes the cells the task asks for too.
Each level is played as the champion evaluation plays it (the level's own seed for its
dynamics and its action sampling, up to 1000 steps); the count is summed from the
env's ``impact`` reward channel (the negative per-step change in the count). Prints
each level's count, length and performance ratio, then the mean ± standard error over
the levels.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sarl_marl.evaluate import checkpoint_of, level_env, levels_of, load_policy  # noqa: E402


@torch.inference_mode()
def impact_count(policy, level, seed: int, baseline: str = "starting-state") -> dict:
    """One evaluation episode of ``level``: its impact count, length and performance."""
    env, obs, act = level_env(level, seed, rewards={"task": "impact"}, baseline=baseline)
    total = 0.0
    for t in range(1000):
        obs, r, _te, _tr, infos = env.step(act(policy, obs, t))
        total += float(r[0, 0])
        if infos["episodes"]:
            record = infos["episodes"][0]
            return {"impact": 0.0 - total, "length": record["length"],
                    "performance_ratio": record["performance_ratio"]}  # fmt: skip
    raise RuntimeError(f"level {level.name} did not end within 1000 steps")


def main(argv: list[str] | None = None) -> int:
    from sarl_marl.trainers.config import TrainConfig

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("checkpoint", help="checkpoint (.pt) or run folder")
    ap.add_argument("--levels", required=True, help="task name, v1.0/<task>, or a .npz file")
    ap.add_argument("--champion", default=None, help="with a run folder: which champion")
    ap.add_argument("--limit", type=int, default=None, help="only the first n levels")
    ap.add_argument("--baseline", default="starting-state", choices=["starting-state", "inaction"])
    ap.add_argument("--seed", type=int, default=TrainConfig.eval_seed,
                    help="evaluation seed (the champion evaluation's)")
    args = ap.parse_args(argv)
    try:
        path = checkpoint_of(args.checkpoint, args.champion)
        levels = levels_of(args.levels, args.limit)
        policy, _ = load_policy(path, (25, 25, 15), 9)
    except (OSError, ValueError) as exc:
        print(f"impact_count: {exc}", file=sys.stderr)
        return 2
    rows = []
    for level in levels:
        row = impact_count(policy, level, args.seed, args.baseline)
        rows.append(row)
        print(f"{Path(str(level.name)).name:<24} impact {row['impact']:>5.0f}  "
              f"length {row['length']:>4}  performance {row['performance_ratio']:.3f}")  # fmt: skip
    counts = np.array([r["impact"] for r in rows])
    se = counts.std(ddof=1) / math.sqrt(len(counts)) if len(counts) > 1 else float("nan")
    print(f"{path}: impact count {counts.mean():.1f} ± {se:.1f} over {len(counts)} levels "
          f"(min {counts.min():.0f}, max {counts.max():.0f}; baseline {args.baseline})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
