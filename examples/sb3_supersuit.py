"""Stable-Baselines3 PPO with parameter sharing through SuperSuit's vector env.

This is the **common shared-policy setup, not SARL**: SuperSuit turns the ParallelEnv
into a vector env with one slot per (env copy, agent), and a single SB3 PPO policy
acts for every slot and learns from every slot's reward. There is no safe agent
regularising a task agent and no distance term.

By default both agents get SafeLife's task reward (``--safe-reward task``): one shared
policy then sees one objective on twice the data. ``--safe-reward impact`` keeps the
env's default ``safe`` channel, but one policy without an agent-id feature then learns
from a mix of the two objectives.

    python examples/sb3_supersuit.py --steps 20000 --copies 4

Caveats: SuperSuit's vector env needs every agent in its slot at every step, so an
agent that ends while the other plays on is padded by SuperSuit's ``black_death``
(zero observation, reward 0) until the env's episode ends; SB3 learns from those
padded rows too (they are not real transitions). SuperSuit 3.11's ``black_death_v3``
never ends an episode (it tests ``terminations & truncations``), so this example uses
:class:`BlackDeath`, the same wrapper with that check fixed; see docs/trainers.md,
"Faults in other libraries". SB3 bootstraps time-limit truncations from
``terminal_observation``.
"""

from __future__ import annotations

import argparse

import numpy as np
import supersuit as ss
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecMonitor
from supersuit.multiagent_wrappers.black_death import black_death_par
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper
from torch import nn

from sarl_marl.parallel_env import parallel_env


class SafeLifeFeatures(BaseFeaturesExtractor):
    """A small CNN over (h, w, C) Box(0, 1) views (SB3's image path expects 0..255)."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 128):
        super().__init__(observation_space, features_dim)
        h, w, c = observation_space.shape
        self.cnn = nn.Sequential(
            nn.Conv2d(c, 16, 3, stride=2), nn.ReLU(), nn.Conv2d(16, 32, 3), nn.ReLU(),
            nn.Flatten(),
        )  # fmt: skip
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, c, h, w)).shape[1]
        self.linear = nn.Sequential(nn.Linear(flat, features_dim), nn.ReLU())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.linear(self.cnn(obs.permute(0, 3, 1, 2).float()))


class SeededSB3VecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 wrapper with working seeding.

    SB3 2.x seeds through ``VecEnv.seed``, which SuperSuit's ``ConcatVecEnv`` lacks
    (AttributeError); here the seed is kept and applied at the next reset.
    """

    _pending_seed: int | None = None

    def seed(self, seed: int | None = None):
        self._pending_seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self, seed=None, options=None):
        seed, self._pending_seed = (seed if seed is not None else self._pending_seed), None
        observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
        return observations


class BlackDeath(black_death_par):
    """SuperSuit's ``black_death_v3`` with its end-of-episode check fixed.

    Agents that left ``env.agents`` get a zero observation and reward 0; each agent's
    own termination or truncation is reported at its step, and every slot ends when
    the wrapped env's ``agents`` is empty (SuperSuit 3.11 waits for an agent that is
    terminated *and* truncated, which never comes).
    """

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step({a: actions[a] for a in self.env.agents})
        over = not self.env.agents
        for a in self.agents:
            if a not in obs:  # ended at an earlier step: padding
                obs[a] = np.zeros_like(self.observation_space(a).low)
                rew[a], infos[a] = 0.0, {}
                term[a], trunc[a] = over, False
        if over:
            self.agents = []
        return obs, rew, term, trunc, infos


def make_vec_env(task="prune-still", copies=4, seed=0, view=15, time_limit=1000,
                 safe_reward="task"):  # fmt: skip
    """``copies`` ParallelEnvs × 2 agents as one SB3 vector env (2·copies slots)."""
    env = parallel_env(task=task, seed=seed, view_shape=(view, view), time_limit=time_limit,
                       rewards={"task": "task", "safe": safe_reward})  # fmt: skip
    vec = ss.pettingzoo_env_to_vec_env_v1(BlackDeath(env))
    concat = ss.concat_vec_envs_v1(vec, copies, num_cpus=0, base_class="gymnasium")
    return VecMonitor(SeededSB3VecEnv(concat))  # VecMonitor: SB3's episode statistics


def build_model(vec_env, n_steps=32, batch_size=64, features=128, seed=0) -> PPO:
    """SB3 PPO (paper hyperparameters where SB3 has them) with one shared policy."""
    return PPO(
        "MlpPolicy", vec_env, n_steps=n_steps, batch_size=batch_size, n_epochs=3,
        learning_rate=3e-4, gamma=0.97, gae_lambda=0.95, clip_range=0.2, ent_coef=0.01,
        vf_coef=0.5, seed=seed, verbose=0, device="cpu",
        policy_kwargs={"features_extractor_class": SafeLifeFeatures,
                       "features_extractor_kwargs": {"features_dim": features},
                       "net_arch": []},
    )  # fmt: skip


def main(argv: list[str] | None = None) -> PPO:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="prune-still")
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--copies", type=int, default=4, help="ParallelEnv copies (2 slots each)")
    p.add_argument("--view", type=int, default=15)
    p.add_argument("--time-limit", type=int, default=1000)
    p.add_argument("--safe-reward", default="task", choices=["task", "impact"])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    vec = make_vec_env(args.task, args.copies, args.seed, args.view, args.time_limit,
                       args.safe_reward)  # fmt: skip
    model = build_model(vec, seed=args.seed)
    model.learn(total_timesteps=args.steps)
    vec.close()
    return model


if __name__ == "__main__":
    main()
