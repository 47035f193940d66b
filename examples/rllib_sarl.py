"""SARL inside RLlib (new API stack): a PPO learner whose ``task`` loss adds β·D.

Two RLModules, ``task`` and ``safe``, play their own copies of each level (the
SafeLife ParallelEnv, through the adapter of ``rllib_independent_ppo.py``). The
``safe`` module trains with plain PPO on its own reward channel (negative impact).
The ``task`` module's PPO loss gets the SARL regulariser (sarl-method.md §1, eq. 1)::

    L_task = L_PPO + β · D(π_task(·|s), stopgrad π_safe(·|s)),   s ~ the task batch

where π_safe is the ``safe`` module's forward pass on the **task** module's batch,
computed without gradient, and D is one of our distances
(:mod:`sarl_marl.trainers.distances`: js, kl, kl-reverse, tv, wd). Because the loss
lives in the Learner, SARL scales over RLlib's env runners and learners unchanged.

    python examples/rllib_sarl.py --iterations 5 --beta 0.01 --distance js
    python examples/rllib_sarl.py --address auto --env-runners 8 --learners 2

Differences from our own trainer (``python -m sarl_marl.train``) are RLlib's PPO
(textbook clipped surrogate, GAE with γλ, RLlib's value clipping and its
minibatching), not the regulariser: on the same logits the added term is the same
function of the same tensors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import torch
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.columns import Columns

from sarl_marl.trainers.distances import make_distance

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rllib_independent_ppo import SMALL_CONV, build_config, ray_init, summarize  # noqa: E402

TASK, SAFE = "task", "safe"
DISTANCE_KEY = "sarl_distance"


class SARLPPOTorchLearner(PPOTorchLearner):
    """PPOTorchLearner adding β·D(π_task, stopgrad π_safe) to the task module's loss.

    Settings come from ``config.learner_config_dict``: ``sarl_beta`` (β, default 0.01),
    ``sarl_distance`` (default "js"), ``sarl_seed`` (the WD random features' seed).
    """

    def build(self) -> None:
        super().build()
        opts = self.config.learner_config_dict
        self.sarl_beta = float(opts.get("sarl_beta", 0.01))
        if self.sarl_beta < 0:
            raise ValueError(f"sarl_beta must be >= 0, got {self.sarl_beta}")
        num_actions = int(self.module[TASK].action_space.n)
        self.sarl_distance = make_distance(
            opts.get("sarl_distance", "js"), num_actions, seed=int(opts.get("sarl_seed", 0))
        )

    def compute_loss_for_module(self, *, module_id, config, batch, fwd_out):
        loss = super().compute_loss_for_module(
            module_id=module_id, config=config, batch=batch, fwd_out=fwd_out
        )
        if module_id != TASK or SAFE not in self.module.keys() or self.sarl_beta == 0:
            return loss
        dist = self.sarl_regulariser(batch, fwd_out)
        self.metrics.log_value((module_id, DISTANCE_KEY), dist.detach(), window=1)
        return loss + self.sarl_beta * dist

    def sarl_regulariser(self, batch: dict[str, Any], fwd_out: dict[str, Any]) -> torch.Tensor:
        """D(π_task(·|s), π_safe(·|s)) over the (unmasked) states of the task batch."""
        logp_task = torch.log_softmax(fwd_out[Columns.ACTION_DIST_INPUTS], -1)
        with torch.no_grad():
            safe_out = self.module[SAFE].forward_train({Columns.OBS: batch[Columns.OBS]})
            logp_safe = torch.log_softmax(safe_out[Columns.ACTION_DIST_INPUTS], -1)
        if Columns.LOSS_MASK in batch:
            mask = batch[Columns.LOSS_MASK].bool()
            logp_task, logp_safe = logp_task[mask], logp_safe[mask]
        return self.sarl_distance(logp_task, logp_safe)


def build_sarl_config(beta: float = 0.01, distance: str = "js", **kwargs):
    """``build_config`` of the independent example with the SARL learner plugged in."""
    config = build_config(**kwargs)
    return config.training(
        learner_class=SARLPPOTorchLearner,
        learner_config_dict={"sarl_beta": beta, "sarl_distance": distance,
                             "sarl_seed": kwargs.get("seed", 0)},
    )  # fmt: skip


def main(argv: list[str] | None = None) -> list[dict[str, float]]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="prune-still")
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--beta", type=float, default=0.01)
    p.add_argument("--distance", default="js", choices=["js", "kl", "kl-reverse", "tv", "wd"])
    p.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    p.add_argument("--env-runners", type=int, default=0)
    p.add_argument("--envs-per-runner", type=int, default=4)
    p.add_argument("--learners", type=int, default=0)
    p.add_argument("--view", type=int, default=25)
    p.add_argument("--time-limit", type=int, default=1000)
    p.add_argument("--small", action="store_true", help="tiny network (smoke tests)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    import ray

    if not ray.is_initialized():
        ray_init(args.address)
    env_config = {"task": args.task, "seed": args.seed, "view_shape": (args.view, args.view),
                  "time_limit": args.time_limit}  # fmt: skip
    config = build_sarl_config(
        args.beta, args.distance, env_config=env_config, env_runners=args.env_runners,
        envs_per_runner=args.envs_per_runner, seed=args.seed,
        conv=SMALL_CONV if args.small else None, hidden=32 if args.small else 512,
    )  # fmt: skip
    config = config.learners(num_learners=args.learners)
    algo = config.build_algo()
    history = []
    try:
        for i in range(args.iterations):
            result = algo.train()
            stats = summarize(result)
            dist = result.get("learners", {}).get(TASK, {}).get(DISTANCE_KEY)
            if dist is not None:
                stats["task/distance"] = float(dist)
            history.append(stats)
            print(f"iter {i + 1}: " + ", ".join(f"{k}={v:.4f}" for k, v in stats.items()))
    finally:
        algo.stop()
    return history


if __name__ == "__main__":
    main()
