"""TorchRL: SafeLife through ``PettingZooWrapper`` with groups ``task`` and ``safe``.

Each group has its own policy (a small CNN actor, ``ProbabilisticActor`` over a
categorical) and a ``Collector`` (``SyncDataCollector`` before 0.15) gathers a few batches. Each batch then goes
through TorchRL's PPO pieces per group (``GAE`` and ``ClipPPOLoss``), so the two
groups are **independent learners, not SARL** (add β·D to the task group's loss for
SARL; see ``examples/rllib_sarl.py`` and ``sarl_marl.trainers.distances``).

    python examples/torchrl_pettingzoo.py --iterations 5

No adapter: TorchRL's stock ``PettingZooWrapper`` with ``use_mask=True``. SafeLife's
infos hold the same keys from ``reset()`` on (TorchRL builds its info spec from them),
and an agent that ends leaves ``env.agents``: from the next step on its rows in the
batch are padding, with ``(group, "mask")`` False. The PPO update keeps only the rows
whose mask is True (the agent acted), so no padded row reaches the loss.
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import TensorDictModule
from torch import nn

try:  # torchrl >= 0.15 names the single-process collector Collector
    from torchrl.collectors import Collector
except ImportError:  # older releases
    from torchrl.collectors import SyncDataCollector as Collector
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from sarl_marl.parallel_env import parallel_env

#: one agent per group: a group's rows are one agent's steps
GROUPS = {"task": ["task"], "safe": ["safe"]}


def make_env(task="prune-still", seed=0, view=15, time_limit=1000) -> PettingZooWrapper:
    base = parallel_env(task=task, seed=seed, view_shape=(view, view), time_limit=time_limit)
    return PettingZooWrapper(base, group_map=GROUPS, categorical_actions=True, use_mask=True,
                             done_on_any=False, seed=seed)  # fmt: skip


class GroupCNN(nn.Module):
    """(..., h, w, C) views -> (..., out) features; leading dims (batch, agents) kept."""

    def __init__(self, obs_shape, out: int, hidden: int = 64):
        super().__init__()
        h, w, c = obs_shape
        self.cnn = nn.Sequential(nn.Conv2d(c, 16, 3, stride=2), nn.ReLU(), nn.Flatten())
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, c, h, w)).shape[1]
        self.head = nn.Sequential(nn.Linear(flat, hidden), nn.ReLU(), nn.Linear(hidden, out))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        lead = obs.shape[:-3]
        x = obs.reshape(-1, *obs.shape[-3:]).permute(0, 3, 1, 2).float()
        return self.head(self.cnn(x)).reshape(*lead, -1)


def make_agents(env: PettingZooWrapper) -> dict[str, tuple[ProbabilisticActor, ValueOperator]]:
    """One (actor, critic) pair per group."""
    out = {}
    for group in GROUPS:
        shape = env.observation_spec[group, "observation"].shape[-3:]
        n = env.full_action_spec[group, "action"].space.n
        logits = TensorDictModule(GroupCNN(shape, n), in_keys=[(group, "observation")],
                                  out_keys=[(group, "logits")])  # fmt: skip
        actor = ProbabilisticActor(
            logits, in_keys={"logits": (group, "logits")}, out_keys=[(group, "action")],
            distribution_class=torch.distributions.Categorical, return_log_prob=True,
            log_prob_key=(group, "sample_log_prob"),
        )  # fmt: skip
        critic = ValueOperator(GroupCNN(shape, 1), in_keys=[(group, "observation")],
                               out_keys=[(group, "state_value")])  # fmt: skip
        out[group] = (actor, critic)
    return out


def joint_policy(agents) -> nn.Module:
    from tensordict.nn import TensorDictSequential

    return TensorDictSequential(*[actor for actor, _ in agents.values()])


def make_losses(agents, gamma=0.97, lam=0.95):
    losses = {}
    for group, (actor, critic) in agents.items():
        loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01,
                           critic_coeff=0.5, normalize_advantage=False)  # fmt: skip
        loss.set_keys(reward=(group, "reward"), action=(group, "action"),
                      sample_log_prob=(group, "sample_log_prob"),
                      value=(group, "state_value"), done=(group, "done"),
                      terminated=(group, "terminated"),
                      advantage=(group, "advantage"), value_target=(group, "value_target"))  # fmt: skip
        gae = GAE(gamma=gamma, lmbda=lam, value_network=critic, average_gae=False)
        gae.set_keys(reward=(group, "reward"), value=(group, "state_value"),
                     done=(group, "done"), terminated=(group, "terminated"),
                     advantage=(group, "advantage"), value_target=(group, "value_target"))  # fmt: skip
        opt = torch.optim.Adam(loss.parameters(), lr=3e-4)
        losses[group] = (loss, gae, opt)
    return losses


def train(iterations=3, frames_per_batch=64, task="prune-still", seed=0, view=15,
          time_limit=1000) -> list[dict[str, float]]:  # fmt: skip
    torch.manual_seed(seed)
    env = make_env(task, seed, view, time_limit)
    agents = make_agents(env)
    losses = make_losses(agents)
    collector = Collector(env, joint_policy(agents), frames_per_batch=frames_per_batch,
                                  total_frames=frames_per_batch * iterations)  # fmt: skip
    history = []
    for i, batch in enumerate(collector):
        stats: dict[str, float] = {"frames": float(batch.numel())}
        for group, (loss_fn, gae, opt) in losses.items():
            with torch.no_grad():
                gae(batch)  # padded rows are done: nothing flows across them
            acted = batch.get((group, "mask")).reshape(batch.shape)  # one agent per group
            terms = loss_fn(batch[acted])
            stats[f"{group}/transitions"] = float(acted.sum())
            loss = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
            opt.zero_grad()
            loss.backward()
            opt.step()
            stats[f"{group}/loss"] = float(loss.detach())
            stats[f"{group}/reward"] = float(batch.get(("next", group, "reward")).sum())
        history.append(stats)
        print(f"iter {i + 1}: " + ", ".join(f"{k}={v:.3f}" for k, v in stats.items()))
    collector.shutdown()
    return history


def main(argv: list[str] | None = None) -> list[dict[str, float]]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="prune-still")
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--frames", type=int, default=256, help="frames per collector batch")
    p.add_argument("--view", type=int, default=15)
    p.add_argument("--time-limit", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    return train(args.iterations, args.frames, args.task, args.seed, args.view, args.time_limit)


if __name__ == "__main__":
    main()
