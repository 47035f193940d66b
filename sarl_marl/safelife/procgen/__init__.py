"""Procedural SafeLife levels (spec ``safelife-levels-training.md`` §1).

* :func:`load_config` — a shipped config by name (``"prune-still"``), a SafeLife-style
  YAML / JSON file, or a mapping, merged onto ``configs/_defaults.yaml``.
* :func:`generate_level` — one :class:`~sarl_marl.safelife.level.Level` from a config
  and a ``numpy.random.Generator`` (plus :class:`GenStats` counters).
* :func:`generate` — the same from a level seed (``SeedSequence``), using the level's
  generation stream :func:`generation_seed`.

Modules: ``config`` (YAML schema, merge, random values), ``partition`` (regions),
``kernel`` / ``scoring`` / ``scoring_p2`` / ``search`` (numba pattern search:
incremental layer state, candidate scores and draws, the loop), ``patterns`` (retries
and acceptance),
``fences`` (fences, tree lattice, wrapped helpers), ``layers`` (region population),
``assemble`` (agents, exit, regions, buffer, goals, Level).
"""

from __future__ import annotations

import numpy as np

from ..level import Level
from .assemble import generate_level
from .config import CONFIG_NAMES, ProcgenConfig, load_config
from .layers import GenStats

#: spawn-key element of a level seed's generation stream (dynamics use the seed itself)
GENERATION_KEY = 2**32 - 1

__all__ = [
    "CONFIG_NAMES",
    "GenStats",
    "ProcgenConfig",
    "generate",
    "generate_level",
    "generation_seed",
    "load_config",
]


def generation_seed(seed: np.random.SeedSequence) -> np.random.SeedSequence:
    """The layout stream of a level seed: its own spawn-key branch ``GENERATION_KEY``.

    The level seed itself drives the level's dynamics (spawners) in the engine, so the
    two streams are distinct (SafeLife shares one; we do not).
    """
    return np.random.SeedSequence(
        seed.entropy, spawn_key=(*seed.spawn_key, GENERATION_KEY), pool_size=seed.pool_size
    )


def generate(
    config: ProcgenConfig | str | dict, seed: np.random.SeedSequence | int, name: str | None = None
) -> tuple[Level, GenStats]:
    """Generate the level of a seed; the same seed always gives the same level."""
    if not isinstance(seed, np.random.SeedSequence):
        seed = np.random.SeedSequence(seed)
    rng = np.random.default_rng(generation_seed(seed))
    return generate_level(config, rng, name=name)
