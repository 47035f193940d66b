"""Learning check: trained runs against a random and a no-op agent (not run in CI).

    for m in ppo baseline sarl-js; do
      python -m sarl_marl.train --task prune-still --method $m --steps 1000000 \
          --eval-every 100000 --out runs/learning-check/$m
    done
    python benchmarks/learning_check.py runs/learning-check/* [--task prune-still]

The runs use the trainer's defaults: SafeLife's shaping (movement penalty 0.1, exit
bonus 0.5), its exit-difficulty ramp and, for the baseline, its penalty ramp, both
fitted to the run's length; champions on the task's SafeLife v1.0 benchmark levels.

Prints, for every run, its final policy and its three champions (shortest episode, best
performance ratio, lowest episodic side effect) with standard errors over the test
levels and the step each was found at, and the same metrics for a uniformly random
agent and an agent that always plays no-op, evaluated by the trainer's own evaluation
code on the same test levels with the same seed. Runs evaluated on other levels (per
their ``test_levels.json``) are refused.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sarl_marl.trainers.champions import FixedPolicy, evaluate  # noqa: E402
from sarl_marl.trainers.config import TrainConfig  # noqa: E402
from sarl_marl.trainers.envs import make_vector_env, resolve_test_levels  # noqa: E402
from sarl_marl.trainers.runner import eval_request  # noqa: E402

METRICS = ("length", "performance_ratio", "side_effect")


def fmt(summary: dict, key: str) -> str:
    se = summary.get(f"{key}_se", math.nan)
    return f"{summary[key]:8.3f} ± {se:5.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "runs", nargs="*", type=Path, help="run directories of python -m sarl_marl.train"
    )
    ap.add_argument("--task", default="prune-still")
    args = ap.parse_args()
    cfg = TrainConfig(task=args.task)
    levels = resolve_test_levels(cfg)
    req = eval_request(cfg, levels.levels)
    print(f"test levels: {req.num_envs} ({levels.source} {levels.path or args.task}, "
          f"sha256 {str(levels.sha256)[:12]}), evaluation seed {cfg.eval_seed}")  # fmt: skip
    print(f"{'agent':40s} {'at step':>9s} " + " ".join(f"{m:>17s}" for m in METRICS))
    for name, policy in (("random agent", FixedPolicy.uniform(9)), ("no-op agent", FixedPolicy.noop(9))):
        summary = evaluate(policy, make_vector_env, req, cfg.eval_seed).summary()
        print(f"{name:40s} {'-':>9s} " + " ".join(fmt(summary, m) for m in METRICS))
    for run in args.runs:
        used = json.loads((run / "test_levels.json").read_text())
        if used.get("sha256") != levels.sha256 or used.get("levels") != len(levels.levels):
            raise SystemExit(f"error: {run} was evaluated on other test levels: {used}")
        data = json.loads((run / "evaluations.json").read_text())
        final = data["evaluations"][-1]
        print(f"{run.name + ' final policy':40s} {final['step']:9d} "
              + " ".join(fmt(final, m) for m in METRICS))  # fmt: skip
        for metric, champ in data["champions"].items():
            label = f"{run.name} best {metric}"[:40]
            print(f"{label:40s} {champ['step']:9d} " + " ".join(fmt(champ, m) for m in METRICS))


if __name__ == "__main__":
    main()
