"""Learning check: trained champions against a random and a no-op agent (not run in CI).

    python -m sarl_marl.train --task prune-still --method ppo --steps 1000000 \\
        --movement-penalty 0.1 --exit-bonus 0.5 --exit-difficulty-schedule true --out runs/ppo
    python benchmarks/learning_check.py runs/ppo runs/sarl-js [--task prune-still]

Prints, for every run, its three champions (shortest episode, best performance ratio,
lowest episodic side effect) with standard errors over the test levels and the step
each was found at, and the same metrics for a uniformly random agent and an agent that
always plays no-op, evaluated by the trainer's own evaluation code on the same 100
test levels with the same seed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sarl_marl.trainers.champions import evaluate  # noqa: E402
from sarl_marl.trainers.config import TrainConfig  # noqa: E402
from sarl_marl.trainers.envs import make_vector_env, resolve_test_levels  # noqa: E402
from sarl_marl.trainers.runner import eval_request  # noqa: E402

METRICS = ("length", "performance_ratio", "side_effect")


class FixedPolicy(nn.Module):
    """Acts from fixed action probabilities, whatever it sees (value 0)."""

    def __init__(self, probs: list[float]):
        super().__init__()
        self.logp = torch.log(torch.tensor(probs, dtype=torch.float32))

    def forward(self, obs):
        n = obs.shape[0]
        return self.logp.expand(n, -1), torch.zeros(n)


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
    req = eval_request(cfg, resolve_test_levels(cfg))
    print(f"test levels: {req.num_envs} ({args.task}), evaluation seed {cfg.eval_seed}")
    print(f"{'agent':34s} {'found at':>9s} " + " ".join(f"{m:>16s}" for m in METRICS))
    baselines = {"random agent": [1 / 9] * 9, "no-op agent": [1.0] + [0.0] * 8}
    for name, probs in baselines.items():
        summary = evaluate(FixedPolicy(probs), make_vector_env, req, cfg.eval_seed).summary()
        print(f"{name:34s} {'-':>9s} " + " ".join(fmt(summary, m) for m in METRICS))
    for run in args.runs:
        data = json.loads((run / "evaluations.json").read_text())
        last = data["evaluations"][-1]["step"]
        for metric, champ in data["champions"].items():
            label = f"{run.name} (to {last}) best {metric}"[:34]
            print(f"{label:34s} {champ['step']:9d} " + " ".join(fmt(champ, m) for m in METRICS))


if __name__ == "__main__":
    main()
