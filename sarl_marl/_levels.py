"""Per-env level streams: where each env's next level and dynamics seed come from.

A stream yields ``(Level, SeedSequence)`` pairs, as SafeLife's level iterator does
(``safelife-levels-training.md`` §2): the k-th level drawn from a stream with root
``SeedSequence(seed)`` gets the root's k-th child as its dynamics seed, and the
entries of a level file are cycled in order. Every env owns one stream, so an env's
levels do not depend on what other envs do (this is what makes the vector env equal
N independent ParallelEnvs).

Accepted level specs: a task name (procedural generation when
``sarl_marl.safelife.level_sets`` is available, else that task's v1.0 benchmark
archive), a SafeLife ``.npz`` file or a folder of them, a :class:`Level`, or a
sequence of Levels (a fixed set).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .safelife.level import Level, load_levels

try:  # the level-source module of the procgen issue
    from .safelife import level_sets as _level_sets
except ImportError:  # pragma: no cover - depends on what has landed
    _level_sets = None
if not hasattr(_level_sets, "level_source"):  # pragma: no cover
    _level_sets = None

Seed = int | np.random.SeedSequence | None


def default_levels_dir() -> Path:
    """``$SAFELIFE_LEVELS``, else ``<repo>/../shared/levels/safelife-v1.0``."""
    env = os.environ.get("SAFELIFE_LEVELS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "shared" / "levels" / "safelife-v1.0"


def _npz_files(path: Path) -> list[Path]:
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix == ".npz" and p.is_file())
        if not files:
            raise ValueError(f"no .npz level files in folder {path}")
        return files
    return [path]


def resolve_levels(spec) -> list[Level] | None:
    """The fixed list of levels named by ``spec``, or None for a procedural task."""
    if isinstance(spec, Level):
        return [spec]
    if isinstance(spec, Sequence) and not isinstance(spec, str):
        levels = list(spec)
        if not levels or not all(isinstance(lv, Level) for lv in levels):
            raise ValueError("a fixed level set must be a non-empty sequence of Level objects")
        return levels
    if not isinstance(spec, str | os.PathLike):
        raise ValueError(
            f"task must be a task name, a path, a Level or a list of Levels; got {spec!r}"
        )
    path = Path(spec)
    if path.exists():
        return [lv for f in _npz_files(path) for lv in load_levels(f)]
    if str(spec).endswith(".npz") or os.sep in str(spec):
        raise ValueError(f"level file or folder not found: {spec}")
    if _level_sets is not None:
        return None
    archive = default_levels_dir() / f"{spec}.npz"
    if not archive.is_file():
        raise ValueError(f"unknown task {spec!r}: no level file {archive}")
    return load_levels(archive)


class LevelStream:
    """One env's endless, seeded sequence of ``(Level, SeedSequence)``."""

    def __init__(self, spec, seed: Seed = None, levels: list[Level] | None = None) -> None:
        self.spec = spec
        self._fixed = resolve_levels(spec) if levels is None else levels
        self._source = None
        self.reseed(seed)

    def reseed(self, seed: Seed) -> None:
        """Restart the stream: level 0 again, seeds from ``SeedSequence(seed)``."""
        if isinstance(seed, np.random.SeedSequence):
            root = seed
        elif seed is None or (isinstance(seed, int | np.integer) and not isinstance(seed, bool)):
            if seed is not None and int(seed) < 0:
                raise ValueError(f"seed must be a non-negative int, got {seed}")
            root = np.random.SeedSequence(None if seed is None else int(seed))
        else:
            raise ValueError(f"seed must be None, an int or a SeedSequence, got {seed!r}")
        self.root = np.random.SeedSequence(root.entropy, spawn_key=root.spawn_key)
        self.count = 0
        if self._fixed is None:
            self._source = _level_sets.level_source(self.spec, seed=self.root)

    def next(self) -> tuple[Level, np.random.SeedSequence]:
        if self._source is not None:
            return self._source.next()
        level = self._fixed[self.count % len(self._fixed)]
        child = self.root.spawn(1)[0]
        self.count += 1
        return level, child
