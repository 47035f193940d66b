"""Per-env level streams: where each env's next level and dynamics seed come from.

A stream is a :class:`sarl_marl.safelife.level_sets.LevelSource` that never ends: the
k-th level drawn from a stream with root ``SeedSequence(seed)`` gets the root's k-th
child as its dynamics seed (SafeLife's iterator, levels/training spec §2). Every env
owns one stream, so an env's levels do not depend on what other envs do (this is what
makes the vector env equal N independent ParallelEnvs).

Fixed entries (level files, Level lists) are **dealt** across the N envs of a vector
env like cards: env ``n`` plays entries ``n, n + N, n + 2N, …`` (mod the entry count),
so N envs over N test levels play each level once. A single env plays them in order.

Accepted level specs: anything :func:`level_sets.make_level_source` accepts — a task
name or SafeLife-style config (procedural generation), a SafeLife ``.npz`` file or a
folder of them, a :class:`Level`, or a list of these.
"""

from __future__ import annotations

from math import gcd

import numpy as np

from .safelife import level_sets

Seed = int | np.random.SeedSequence | None


def parse_levels(spec) -> list:
    """The entries of a level spec (files are read once, here)."""
    return level_sets.make_level_source(spec).entries


def dealt(entries: list, n: int, num_envs: int) -> list:
    """Env ``n``'s cycle of entries: ``n, n + N, …`` modulo ``len(entries)``."""
    count = len(entries)
    period = count // gcd(count, num_envs)
    return [entries[(n + k * num_envs) % count] for k in range(period)]


def root_seed(seed: Seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key)
    if seed is None or (isinstance(seed, int | np.integer) and not isinstance(seed, bool)):
        if seed is not None and int(seed) < 0:
            raise ValueError(f"seed must be a non-negative int, got {seed}")
        return np.random.SeedSequence(None if seed is None else int(seed))
    raise ValueError(f"seed must be None, an int or a SeedSequence, got {seed!r}")


class LevelStream:
    """One env's endless, seeded sequence of ``(Level, SeedSequence)``."""

    def __init__(self, entries: list, seed: Seed = None, distinct_levels: int | None = None):
        self.entries = entries
        self.distinct_levels = distinct_levels
        self.reseed(seed)

    def reseed(self, seed: Seed) -> None:
        """Restart the stream: entry 0 again, seeds from ``SeedSequence(seed)``."""
        self.source = level_sets.LevelSource(
            self.entries, root_seed(seed), repeat_levels=True, distinct_levels=self.distinct_levels
        )

    def next(self):
        return self.source.next()

    def mark(self) -> tuple:
        """Where the stream stands, for :meth:`rollback` (also across a :meth:`reseed`)."""
        return self.source, self.source.mark()

    def rollback(self, mark: tuple) -> None:
        """Undo the draws and reseeds made since :meth:`mark`."""
        self.source, at = mark
        self.source.rollback(at)

    def state_dict(self) -> dict:
        return self.source.state_dict()

    def checked_state(self, state, shape: tuple[int, int] | None = None) -> tuple:
        """:meth:`load_state_dict`'s input, validated (its cached levels of board ``shape``
        with one agent); changes nothing."""
        try:
            parsed = self.source.checked_state(state)
        except ValueError as err:
            raise ValueError(f"malformed level stream ({err})") from err
        for i, (lv, _) in enumerate(parsed[2]):
            if (shape is not None and lv.shape != tuple(shape)) or len(lv.agent_locs) != 1:
                raise ValueError(f"level stream cache[{i}] is {lv.shape} with "
                                 f"{len(lv.agent_locs)} agents; this env plays {shape} with 1")  # fmt: skip
        return parsed

    def apply_state(self, parsed: tuple) -> None:
        """Set the output of :meth:`checked_state`."""
        self.source.apply_state(parsed)

    def load_state_dict(self, state: dict, shape: tuple[int, int] | None = None) -> None:
        self.apply_state(self.checked_state(state, shape))
