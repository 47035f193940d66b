"""Rollout storage for one learning agent: preallocated (T, N, ...) tensors.

Row ``t`` holds the transition taken from observation ``obs[t]``: the sampled action,
its old log-probability and value, the reward, and the env's per-agent flags:
``active`` (the transition is real — waiting agents are masked out of every loss),
``ended`` (the agent's episode ended here: exit, inactive or time limit) and
``bootstrap`` (value credited after an ended transition: 0, or V(final obs) for a
bootstrapped truncation). ``next_value`` is V of the observation after the window.
All buffers live on the learner's device (observations stay uint8 there).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass
class Batch:
    """Active transitions of one window, flattened to (M, ...)."""

    obs: Tensor
    actions: Tensor
    logp: Tensor
    values: Tensor
    advantages: Tensor
    returns: Tensor

    def __len__(self) -> int:
        return int(self.actions.shape[0])


class Rollout:
    """One agent's window of T steps in N envs; buffers allocated once."""

    def __init__(
        self,
        steps: int,
        num_envs: int,
        obs_shape: tuple[int, ...],
        device: torch.device | str = "cpu",
    ):
        if steps < 1 or num_envs < 1:
            raise ValueError(f"rollout needs steps >= 1 and num_envs >= 1, got {steps}, {num_envs}")
        shape = (steps, num_envs)
        on = {"device": device}
        self.obs = torch.zeros(shape + tuple(obs_shape), dtype=torch.uint8, **on)
        self.actions = torch.zeros(shape, dtype=torch.int64, **on)
        self.logp = torch.zeros(shape, **on)
        self.values = torch.zeros(shape, **on)
        self.rewards = torch.zeros(shape, **on)
        self.active = torch.zeros(shape, dtype=torch.bool, **on)
        self.ended = torch.zeros(shape, dtype=torch.bool, **on)
        self.bootstrap = torch.zeros(shape, **on)
        self.next_value = torch.zeros(num_envs, **on)

    @property
    def steps(self) -> int:
        return int(self.actions.shape[0])

    def batch(self, advantages: Tensor, returns: Tensor) -> Batch:
        """Flatten the active transitions (time-major order) with their targets."""
        mask = self.active.reshape(-1)
        obs = self.obs.reshape((-1,) + tuple(self.obs.shape[2:]))
        return Batch(
            obs=obs.index_select(0, mask.nonzero()[:, 0]),  # several x faster than obs[mask]
            actions=self.actions.reshape(-1)[mask],
            logp=self.logp.reshape(-1)[mask],
            values=self.values.reshape(-1)[mask],
            advantages=advantages.reshape(-1)[mask],
            returns=returns.reshape(-1)[mask],
        )
