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

from dataclasses import replace

import numpy as np

from . import rewards as _rewards
from .rewards import BaselineSnapshots
from .safelife.engine import Snapshot

__all__ = [
    "BASELINES",
    "BaselineSnapshots",
    "EnvBaselines",
    "call",
    "derived_seed",
    "gather",
    "resolve",
]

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


class EnvBaselines(_rewards.Baseline):
    """:class:`sarl_marl.rewards.Baseline` with one board per *env*, shared by its copies.

    A baseline depends only on the level and its seed, never on the agent's actions, so
    the A copies of an env share one (B = N·A boards, N baselines).
    """

    def __init__(self, kind: str, state, num_agents: int) -> None:
        if kind not in BASELINES:
            raise ValueError(f"baseline must be one of {BASELINES}, got {kind!r}")
        self.num_agents = int(num_agents)
        a = self.num_agents
        super().__init__(kind, state.board[::a], state.agent_locs[::a])

    def reset_envs(self, state, envs: np.ndarray, seeds) -> None:
        first = np.asarray(envs) * self.num_agents
        seqs = [derived_seed(s, BASELINE_KEY) for s in seeds]
        self.reset(envs, state.board[first], seqs, agent_locs=state.agent_locs[first])

    def advance_envs(self, state) -> None:
        self.advance(_SpawnProb(state.spawn_prob[:: self.num_agents]))

    def rows(self, rows: np.ndarray, snap: Snapshot) -> Snapshot:
        """The baseline of boards ``rows`` (goals and exits from ``snap`` of those rows)."""
        env = rows // self.num_agents
        return Snapshot(self.board[env], snap.goals, self.agent_locs[env], snap.exit_mask)


class _SpawnProb:
    """The one field of a game state that ``Baseline.advance`` reads."""

    def __init__(self, spawn_prob: np.ndarray) -> None:
        self.spawn_prob = spawn_prob


def gather(state, rows: np.ndarray) -> Snapshot:
    """Snapshot (copies) of boards ``rows`` of a game state."""
    return Snapshot(state.board[rows], state.goals[rows], state.agent_locs[rows],
                    state.exit_mask[rows])  # fmt: skip


def sub_events(events, rows: np.ndarray, nb: int):
    """The step events of boards ``rows`` (all of them when ``rows`` covers every board)."""
    if len(rows) == nb:
        return events
    return replace(
        events, reward=events.reward[rows], active_before=events.active_before[rows],
        over=events.over[rows], exited=events.exited[rows], times_up=events.times_up[rows],
    )  # fmt: skip


def call(fn, rows, before, after, baselines: EnvBaselines, base_before, events, nb) -> np.ndarray:
    """``fn`` on boards ``rows``: ``(len(rows),)`` float32 (shape checked)."""
    base = BaselineSnapshots(base_before, baselines.rows(rows, after))
    vals = np.asarray(fn(before, after, base, sub_events(events, rows, nb)), dtype=np.float32)
    if vals.shape not in ((len(rows), 1), (len(rows),)):
        raise ValueError(
            f"reward function {fn!r} returned shape {vals.shape}, expected {(len(rows), 1)}"
        )
    return vals.reshape(len(rows))
