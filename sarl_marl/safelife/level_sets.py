"""Level sources: where an environment's levels come from (spec §2, §3).

:func:`make_level_source` returns a :class:`LevelSource`; ``source.next()`` gives
``(level, seed)`` where ``seed`` is the level's ``SeedSequence`` (pass it to the engine:
it drives the level's dynamics). A spec is

* a procedural config: a shipped name (``"prune-still"``, ``"random/prune-still"``), a
  SafeLife-style ``.yaml`` / ``.json`` file, a mapping or a ``ProcgenConfig`` —
  endless, seeded generation;
* a SafeLife ``.npz`` file (one level or a ``levels`` archive, e.g. the v1.0
  benchmarks) or a folder (its direct ``.npz`` / ``.yaml`` / ``.json`` files, sorted);
* a ``Level`` object, or a list mixing any of these.

Iteration follows SafeLife's level iterator: entries are cycled in order (no
shuffling, quirk I1); the k-th level gets the k-th child of ``SeedSequence(seed)``
(``root.spawn(1)[0]``), also for static levels, so each repetition of a file level gets
fresh dynamics (I2); ``repeat_levels`` defaults to true iff any entry is procedural;
``distinct_levels = N`` makes only N levels (cycling the entries as needed) and then
cycles through them with their seeds (identical repeats); with ``repeat_levels=False``
it stops after those N. Procedural levels are titled ``<config>-e<k>``.

:func:`test_set` is a fixed set of 100 levels per task made by our generator from
:data:`TEST_SET_SEED` on the spawn-key branch :data:`TEST_BRANCH`, disjoint from every
training stream (whose level seeds have spawn keys ``(k,)``); it is generated on first
use and cached atomically under :func:`cache_dir`, keyed by the generator's source, the
config and numpy's version (:func:`test_set_key`), so a change that alters the levels
can never reuse old ones. SafeLife's own v1.0 benchmark files ship with the package
(:mod:`.benchmark_levels`; level spec ``"v1.0/<task>"``). :func:`make_fixed_set` saves N
generated levels
as an archive that :func:`make_level_source` can read back.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_write
from . import benchmark_levels
from ._cache import cache_dir, generator_digest
from .level import Level, levels_array, levels_from_archive, load_levels, save_levels
from .procgen import GenStats, ProcgenConfig, generate, load_config
from .procgen.config import find_config
from .serial import level_from, level_state, seedseq_from, seedseq_state

log = logging.getLogger(__name__)

SeedSequence = np.random.SeedSequence
#: entropy of the fixed test sets (and of the seeds given to benchmark files)
TEST_SET_SEED = 20191101
#: spawn-key branch of the test sets; training level seeds have keys (k,), never this
TEST_BRANCH = 2**32 - 2
TEST_SET_SIZE = 100
_LEVEL_SUFFIXES = (".npz", ".yaml", ".yml", ".json")


@dataclass(frozen=True)
class _Entry:
    config: ProcgenConfig | None = None
    level: Level | None = None


def _entries_from_path(path: Path) -> list[_Entry]:
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix in _LEVEL_SUFFIXES)
        if not files:
            raise ValueError(f"level folder {path} has no .npz / .yaml / .json files")
        return [e for f in files for e in _entries_from_path(f)]
    if path.suffix == ".npz":
        return [_Entry(level=lv) for lv in load_levels(path)]
    return [_Entry(config=load_config(path))]


def _entries(spec: Any) -> list[_Entry]:
    if isinstance(spec, Level):
        return [_Entry(level=spec)]
    if isinstance(spec, ProcgenConfig | dict):
        return [_Entry(config=load_config(spec))]
    if isinstance(spec, str | os.PathLike):
        path = Path(spec)
        if path.exists():
            return _entries_from_path(path)
        shipped = benchmark_levels.resolve_spec(str(spec))
        if shipped is not None:
            return _entries_from_path(shipped)
        if find_config(spec) is not None:
            return [_Entry(config=load_config(spec))]
        raise ValueError(f"level source {str(spec)!r}: no such file, folder or procgen config")
    if isinstance(spec, Sequence) and not isinstance(spec, bytes):
        out = [e for item in spec for e in _entries(item)]
        if not out:
            raise ValueError("level source: empty list of specs")
        return out
    raise ValueError(f"level source: unsupported spec {spec!r}")


class LevelSource:
    """An iterator of ``(Level, SeedSequence)`` pairs (see the module docstring).

    Attributes: ``count`` (levels handed out), ``gen_stats`` (summed generation
    counters: ``pattern_layers``, ``failed_layers`` — pattern layers that fell back to no
    pattern — and ``pattern_tries``).
    """

    def __init__(
        self,
        entries: list[_Entry],
        seed: int | SeedSequence | None = None,
        repeat_levels: bool | None = None,
        distinct_levels: int | None = None,
    ) -> None:
        if distinct_levels is not None and int(distinct_levels) < 1:
            raise ValueError(f"distinct_levels must be >= 1, got {distinct_levels}")
        self.entries = entries
        self.root = seed if isinstance(seed, SeedSequence) else SeedSequence(seed)
        self.repeat_levels = (
            any(e.config is not None for e in entries)
            if repeat_levels is None
            else bool(repeat_levels)
        )
        self.distinct_levels = None if distinct_levels is None else int(distinct_levels)
        self.count = 0
        self.gen_stats = GenStats()
        self._cache: list[tuple[Level, SeedSequence]] = []

    def __iter__(self) -> Iterator[tuple[Level, SeedSequence]]:
        return self

    def __next__(self) -> tuple[Level, SeedSequence]:
        return self.next()

    def next(self) -> tuple[Level, SeedSequence]:
        """The next ``(level, dynamics seed)``; StopIteration at the end of a finite pass."""
        k = self.count
        n = self.distinct_levels
        if n is not None and k >= n and self._cache:
            if not self.repeat_levels:
                raise StopIteration
            self.count += 1
            level, seed = self._cache[k % len(self._cache)]
            return level.copy(), seed
        if not self.repeat_levels and k >= (len(self.entries) if n is None else n):
            raise StopIteration
        entry = self.entries[k % len(self.entries)]
        seed = self.root.spawn(1)[0]
        if entry.config is not None:
            level, stats = generate(
                entry.config, seed, name=f"{entry.config.name}-e{seed.spawn_key[-1]}"
            )
            self._add_stats(stats)
        else:
            level = entry.level.copy()
        self.count += 1
        if n is not None and len(self._cache) < n:
            self._cache.append((level.copy(), seed))
        return level, seed

    def state_dict(self) -> dict:
        """Where the source stands, as plain data: its root seed (with the children spawned
        so far), the number of levels handed out and the levels kept for ``distinct_levels``.
        Generation counters are not included."""
        return {
            "root": seedseq_state(self.root),
            "count": int(self.count),
            "cache": [(level_state(lv), seedseq_state(sq)) for lv, sq in self._cache],
        }

    def checked_state(self, state: Any) -> tuple[SeedSequence, int, list]:
        """``(root, count, cache)`` of :meth:`state_dict` output, validated; changes nothing."""
        if not isinstance(state, dict) or not {"root", "count", "cache"} <= set(state):
            raise ValueError("level source state: malformed (needs root, count and cache)")
        root = seedseq_from(state["root"], "level source state: root")
        if root is None:
            raise ValueError("level source state: root must be a seed sequence")
        count = state["count"]
        if not isinstance(count, int | np.integer) or isinstance(count, bool) or count < 0:
            raise ValueError(f"level source state: count must be an integer >= 0, got {count!r}")
        saved = state["cache"]
        limit = self.distinct_levels or 0
        if not isinstance(saved, list | tuple) or len(saved) > limit:
            raise ValueError(f"level source state: cache must be a list of at most {limit} "
                             "(level, seed) pairs")  # fmt: skip
        cache = []
        for i, pair in enumerate(saved):
            if not isinstance(pair, list | tuple) or len(pair) != 2:
                raise ValueError(f"level source state: cache[{i}] must be a (level, seed) pair")
            seq = seedseq_from(pair[1], f"level source state: cache[{i}] seed")
            if seq is None:
                raise ValueError(f"level source state: cache[{i}] has no seed")
            cache.append((level_from(pair[0], f"level source state: cache[{i}]"), seq))
        return root, int(count), cache

    def apply_state(self, parsed: tuple[SeedSequence, int, list]) -> None:
        """Set the output of :meth:`checked_state`."""
        self.root, self.count, self._cache = parsed

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict` output (a source over the same entries)."""
        self.apply_state(self.checked_state(state))

    def mark(self) -> tuple:
        """Where the source stands now, for :meth:`rollback` (cheap: no level copies)."""
        return seedseq_state(self.root), self.count, len(self._cache)

    def rollback(self, mark: tuple) -> None:
        """Return to a :meth:`mark` (undo the draws made since)."""
        root, self.count, n_cache = mark
        self.root = seedseq_from(root)
        del self._cache[n_cache:]

    def take(self, n: int) -> list[tuple[Level, SeedSequence]]:
        """The next ``n`` pairs (fewer if a finite source ends)."""
        out = []
        for _ in range(n):
            try:
                out.append(self.next())
            except StopIteration:
                break
        return out

    def _add_stats(self, stats: GenStats) -> None:
        g = self.gen_stats
        g.pattern_layers += stats.pattern_layers
        g.failed_layers += stats.failed_layers
        g.pattern_tries += stats.pattern_tries


def make_level_source(
    spec: Any,
    seed: int | SeedSequence | None = None,
    *,
    repeat_levels: bool | None = None,
    distinct_levels: int | None = None,
) -> LevelSource:
    """A :class:`LevelSource` over ``spec`` (config name / file / folder / Level / list)."""
    return LevelSource(_entries(spec), seed, repeat_levels, distinct_levels)


def make_fixed_set(spec: Any, n: int, seed: int, path: str | os.PathLike) -> Path:
    """Generate ``n`` levels of ``spec`` from ``seed`` and save them as one archive."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    pairs = make_level_source(spec, seed, repeat_levels=True).take(n)
    return save_levels([lv for lv, _ in pairs], path)


# --- fixed test sets -----------------------------------------------------------------


def _test_seeds(n: int) -> list[SeedSequence]:
    return [SeedSequence(TEST_SET_SEED, spawn_key=(TEST_BRANCH, k)) for k in range(n)]


def test_set_key(cfg: ProcgenConfig) -> str:
    """The cache key of a config's generated levels: a SHA-256 prefix over the generator's
    source (:func:`._cache.generator_digest`), the config's contents and numpy's version
    (``Generator`` methods may change their streams between numpy versions)."""
    text = json.dumps(cfg.params, sort_keys=True, default=str)
    key = f"{generator_digest()}\n{text}\n{np.__version__}"
    return hashlib.sha256(key.encode()).hexdigest()[:16]


test_set_key.__test__ = False  # not a pytest test when imported into a test module


def test_set(
    task: str, n: int = TEST_SET_SIZE, cache: str | os.PathLike | None = None
) -> list[tuple[Level, SeedSequence]]:
    """The fixed test set of a procedural config: ``n`` levels and their seeds.

    Level k has seed ``SeedSequence(TEST_SET_SEED, spawn_key=(TEST_BRANCH, k))``. The
    levels are cached (atomically) in ``cache`` / :func:`cache_dir` ``/ "levels"``, keyed
    by :func:`test_set_key`, with the SHA-256 of their records stored beside them: a
    file whose records do not match it, or that is damaged or holds another count, is
    rebuilt. When the folder cannot be written the levels are made in memory (with a
    warning); temporary files that a killed writer left there over
    :data:`STALE_TMP_SECONDS` ago are removed.
    """
    cfg = load_config(task)
    seeds = _test_seeds(n)
    folder = Path(cache) if cache is not None else cache_dir() / "levels"
    path = folder / f"{cfg.name}-test{n}-s{TEST_SET_SEED}-{test_set_key(cfg)}.npz"
    levels = _read_cached(path, n)
    if levels is None:
        root = SeedSequence(TEST_SET_SEED, spawn_key=(TEST_BRANCH,))
        levels = [lv for lv, _ in LevelSource([_Entry(config=cfg)], root).take(n)]
        _write_cached(levels, path)
    for lv in levels:
        lv.name = Path(lv.name).name
    return list(zip(levels, seeds, strict=True))


#: a temporary file in the level cache older than this (seconds) is a dead writer's
STALE_TMP_SECONDS = 3600


def _read_cached(path: Path, n: int) -> list[Level] | None:
    """The cached levels at ``path`` if the file is whole and its hash matches, else None."""
    try:
        if not path.is_file():
            return None
        with np.load(path, allow_pickle=False) as data:
            records, digest = data["levels"], str(data["sha256"])
        if hashlib.sha256(records.tobytes()).hexdigest() != digest:
            raise ValueError("its records do not match their stored SHA-256")
        levels = levels_from_archive(records, path.with_suffix(""))
    except Exception as err:  # damaged, foreign, unreadable: rebuild it
        log.warning("rebuilding the test-set cache %s: %s", path, err)
        return None
    return levels if len(levels) == n else None


def _write_cached(levels: list[Level], path: Path) -> None:
    records = levels_array(levels)
    digest = np.array(hashlib.sha256(records.tobytes()).hexdigest())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        now = time.time()
        for tmp in path.parent.glob(".*.tmp"):  # atomic_write's, left by killed writers
            with contextlib.suppress(OSError):
                if now - tmp.stat().st_mtime > STALE_TMP_SECONDS:
                    tmp.unlink()
        with atomic_write(path) as fh:
            np.savez_compressed(fh, levels=records, sha256=digest)
    except OSError as err:
        log.warning("test-set cache %s not written (%s); the levels stay in memory", path, err)


test_set.__test__ = False  # not a pytest test when imported into a test module
