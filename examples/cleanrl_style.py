"""A single-file PPO loop on SafeLife, CleanRL style: the minimum a user needs.

Only the public env API is used (``sarl_marl.vector.SafeLifeVectorEnv``: spaces,
``reset``/``step`` arrays, ``infos["active"]``, ``agent_done``, ``agent_truncated``,
``final_obs``, ``episodes``). Each agent (``task``, ``safe``) has its own small
actor-critic and learns from its own reward channel. ``--beta > 0`` adds the SARL
regulariser β·JS(π_task, stopgrad π_safe) on the task agent's states, written inline
(our library version is :func:`sarl_marl.trainers.distances.js_divergence`); with
``--beta 0`` the two agents are independent learners.

    python examples/cleanrl_style.py --steps 20000 --beta 0.01

``--shared-board`` plays SafeLife's own multi-agent mode instead
(:class:`sarl_marl.shared_env.SafeLifeSharedVectorEnv`, same array API): the in-game
agents of a multi-agent level share one board, each with its own points table, and
learn as independent PPO agents (no SARL term: there is no task/safe pair)::

    python examples/cleanrl_style.py --shared-board --task multi-agent/asym1 --steps 20000

Rules of the env worth copying into any trainer:

* a waiting agent (it exited, the others still play) has ``active == False``: its
  transition is not real; leave it out of the loss;
* ``agent_done`` ends an episode (no bootstrap); ``agent_truncated`` is the time
  limit: bootstrap with the value of ``infos["final_obs"]`` (autoreset is same-step,
  so ``obs`` is already the next episode's first observation).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from sarl_marl.shared_env import SafeLifeSharedVectorEnv
from sarl_marl.vector import SafeLifeVectorEnv


@dataclass
class Args:
    task: str = "prune-still"
    steps: int = 20_000
    envs: int = 8
    rollout: int = 32
    view: int = 15
    time_limit: int = 1000
    lr: float = 3e-4
    gamma: float = 0.97
    gae_lambda: float = 0.95
    epochs: int = 3
    minibatches: int = 4
    clip: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    beta: float = 0.0
    hidden: int = 128
    seed: int = 0
    shared_board: bool = False


class Agent(nn.Module):
    """Small CNN actor-critic over (N, h, w, C) uint8 views."""

    def __init__(self, obs_shape: tuple[int, ...], num_actions: int, hidden: int):
        super().__init__()
        h, w, c = obs_shape
        self.body = nn.Sequential(
            nn.Conv2d(c, 16, 3, stride=2), nn.ReLU(), nn.Conv2d(16, 32, 3), nn.ReLU(),
            nn.Flatten(),
        )  # fmt: skip
        with torch.no_grad():
            flat = self.body(torch.zeros(1, c, h, w)).shape[1]
        self.trunk = nn.Sequential(nn.Linear(flat, hidden), nn.ReLU())
        self.pi, self.v = nn.Linear(hidden, num_actions), nn.Linear(hidden, 1)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.trunk(self.body(obs.permute(0, 3, 1, 2).float()))
        return torch.log_softmax(self.pi(x), -1), self.v(x)[:, 0]


def js(logp: torch.Tensor, logq: torch.Tensor) -> torch.Tensor:
    """Per-state Jensen-Shannon divergence; mixture in log space."""
    logm = torch.logsumexp(torch.stack((logp, logq)), 0) - math.log(2.0)
    return 0.5 * ((logp.exp() * (logp - logm)).sum(-1) + (logq.exp() * (logq - logm)).sum(-1))


def gae(rewards, values, ended, next_value, gamma, lam):
    """GAE(λ) over a (T, N) window; ``ended`` cuts the recursion and the bootstrap."""
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(rewards.shape[0])):
        nxt = next_value if t == rewards.shape[0] - 1 else values[t + 1]
        cont = 1.0 - ended[t]
        delta = rewards[t] + gamma * nxt * cont - values[t]
        last = delta + gamma * lam * cont * last
        adv[t] = last
    return adv, adv + values


def ppo_update(agent, opt, b, args: Args, safe_logp=None) -> float:
    """PPO epochs over the active transitions ``b``; returns the mean JS term."""
    n = len(b["actions"])
    rng = np.random.default_rng(args.seed)
    dists = []
    for _ in range(args.epochs):
        for idx in np.array_split(rng.permutation(n), args.minibatches):
            logp_all, value = agent(b["obs"][idx])
            logp = logp_all.gather(1, b["actions"][idx, None])[:, 0]
            adv = b["adv"][idx]
            adv = (adv - adv.mean()) / (adv.std() + 1e-8) if len(idx) > 1 else adv
            ratio = (logp - b["logp"][idx]).exp()
            pg = -torch.min(ratio * adv, ratio.clamp(1 - args.clip, 1 + args.clip) * adv).mean()
            v_loss = 0.5 * ((value - b["ret"][idx]) ** 2).mean()
            entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
            loss = pg + args.vf_coef * v_loss - args.ent_coef * entropy
            if safe_logp is not None:
                d = js(logp_all, safe_logp[idx]).mean()
                loss = loss + args.beta * d
                dists.append(d.item())
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
            opt.step()
    return float(np.mean(dists)) if dists else 0.0


def train(args: Args) -> dict[str, list[float]]:
    torch.manual_seed(args.seed)
    make = SafeLifeSharedVectorEnv if args.shared_board else SafeLifeVectorEnv
    env = make(num_envs=args.envs, task=args.task, seed=args.seed,
               view_shape=(args.view, args.view), time_limit=args.time_limit)  # fmt: skip
    N, A, T = env.num_envs, env.num_agents, args.rollout
    shape, k = env.single_observation_space.shape, int(env.single_action_space.n)
    agents = [Agent(shape, k, args.hidden) for _ in env.agents]
    opts = [torch.optim.Adam(a.parameters(), lr=args.lr, eps=1e-5) for a in agents]
    obs = torch.from_numpy(env.reset(seed=args.seed)[0])
    log: dict[str, list[float]] = {"distance": []}
    for name in env.agents:
        log[f"return_{name}"], log[f"side_effect_{name}"] = [], []
    steps, t0 = 0, time.perf_counter()
    while steps < args.steps:
        buf = {
            key: [] for key in ("obs", "actions", "logp", "values", "rewards", "ended", "active")
        }
        for _ in range(T):
            with torch.no_grad():
                outs = [agents[i](obs[:, i]) for i in range(A)]
            acts = torch.stack(
                [torch.distributions.Categorical(logits=lp).sample() for lp, _ in outs], 1
            )
            nobs, rew, _term, _trunc, info = env.step(acts.numpy())
            rew = torch.as_tensor(rew, dtype=torch.float32)
            cut = torch.as_tensor(info["agent_truncated"])
            if cut.any():  # bootstrap the time limit with V(final observation)
                final = torch.from_numpy(info["final_obs"])
                with torch.no_grad():
                    for i in range(A):
                        rew[:, i] += args.gamma * agents[i](final[:, i])[1] * cut[:, i]
            for key, val in (("obs", obs), ("actions", acts), ("rewards", rew),
                             ("logp", torch.stack([lp.gather(1, acts[:, i, None])[:, 0] for i, (lp, _) in enumerate(outs)], 1)),
                             ("values", torch.stack([v for _, v in outs], 1)),
                             ("ended", torch.as_tensor(info["agent_done"] | info["agent_truncated"]).float()),
                             ("active", torch.as_tensor(info["active"]))):  # fmt: skip
                buf[key].append(val)
            for ep in info["episodes"]:
                log[f"return_{ep['agent']}"].append(ep["return"])
                log[f"side_effect_{ep['agent']}"].append(ep["side_effect"])
            obs = torch.from_numpy(nobs)
            steps += N
        b = {key: torch.stack(v) for key, v in buf.items()}  # (T, N, A, ...)
        with torch.no_grad():
            next_v = torch.stack([agents[i](obs[:, i])[1] for i in range(A)], 1)
        for i in range(A):  # the task agent's target: the safe policy before its update
            adv, ret = gae(b["rewards"][:, :, i], b["values"][:, :, i], b["ended"][:, :, i],
                           next_v[:, i], args.gamma, args.gae_lambda)  # fmt: skip
            live = b["active"][:, :, i].reshape(-1)
            flat = {"obs": b["obs"][:, :, i].reshape(-1, *shape)[live],
                    "actions": b["actions"][:, :, i].reshape(-1)[live],
                    "logp": b["logp"][:, :, i].reshape(-1)[live],
                    "adv": adv.reshape(-1)[live], "ret": ret.reshape(-1)[live]}  # fmt: skip
            safe_logp = None
            if env.agents[i] == "task" and args.beta > 0 and "safe" in env.agents:
                with torch.no_grad():
                    safe_logp = agents[env.agents.index("safe")](flat["obs"])[0]
            if len(flat["actions"]) > 1:
                d = ppo_update(agents[i], opts[i], flat, args, safe_logp)
                if env.agents[i] == "task":
                    log["distance"].append(d)
        returns = "  ".join(f"{name} return {np.mean(log[f'return_{name}'][-20:]):.2f}"
                            for name in env.agents if log[f"return_{name}"])  # fmt: skip
        print(f"steps {steps:7d}  {steps / (time.perf_counter() - t0):6.0f} steps/s  {returns}")
    return log


def parse_args(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, default in Args().__dict__.items():
        if isinstance(default, bool):
            p.add_argument(f"--{name.replace('_', '-')}", action="store_true")
        else:
            p.add_argument(f"--{name.replace('_', '-')}", type=type(default), default=default)
    return Args(**vars(p.parse_args(argv)))


if __name__ == "__main__":
    train(parse_args())
