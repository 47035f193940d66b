"""Reward channels and baselines as the env core uses them (over :mod:`sarl_marl.rewards`).

A channel is ``"task"`` (SafeLife's task reward, read straight from the step events), a
name registered in :mod:`sarl_marl.rewards`, or a callable with its protocol
``fn(before, after, baseline, events) -> (B, A)``. Resolved functions may be closures
(registry factories), so the core keeps the specs and re-resolves them after unpickling.

Seeds: the inaction baseline of a level copy, and its episodic side-effect rollouts,
get generators of their own derived from the level's dynamics seed, so they are the same
for every copy of a level and reproducible.
"""

from __future__ import annotations

import numpy as np

from . import rewards as _rewards
from .rewards import BaselineSnapshots

__all__ = ["BASELINES", "BaselineSnapshots", "Baselines", "derived_seed", "resolve"]

BASELINES = tuple(_rewards.BASELINES)
BASELINE_KEY = 0x5AFE
SIDE_EFFECT_KEY = 0x5E5C


def derived_seed(seq: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    """A seed of its own for consumer ``key``, derived from a level's dynamics seed."""
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, key))


def resolve(spec, what: str):
    """A channel: ``None`` for the built-in task reward, else the reward callable."""
    if isinstance(spec, str) and spec == "task":
        return None
    if not (callable(spec) or isinstance(spec, str)):
        raise ValueError(f"{what}: a reward must be a registered name or a callable, got {spec!r}")
    try:
        return _rewards.get_reward(spec)
    except ValueError as err:
        raise ValueError(f"{what}: unknown reward name {spec!r} ({err})") from err


class Baselines(_rewards.Baseline):
    """:class:`sarl_marl.rewards.Baseline` over all boards of a core, seeded per level."""

    def __init__(self, kind: str, state) -> None:
        if kind not in BASELINES:
            raise ValueError(f"baseline must be one of {BASELINES}, got {kind!r}")
        super().__init__(kind, state.board, state.agent_locs)

    def reset_from(self, state, idx: np.ndarray, seeds) -> None:
        seqs = [derived_seed(s, BASELINE_KEY) for s in seeds]
        self.reset(idx, state.board[idx], seqs, agent_locs=state.agent_locs[idx])
