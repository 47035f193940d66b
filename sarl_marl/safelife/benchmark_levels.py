"""SafeLife's v1.0 benchmark levels, shipped with the package (Apache-2.0 data).

Eight archives of 100 levels each, the fixed test levels of the SARL paper: see
``levels/v1.0/NOTICE.md`` for their origin, license and checksums. They were generated
without a recorded seed, so they are data, not something our generator can rebuild.

* :data:`BENCHMARK_TASKS` — the tasks that have one;
* :func:`benchmark_path` — the shipped file of a task (``None`` for other tasks);
* :func:`resolve_spec` — level specs ``"v1.0/<task>"`` or ``"benchmarks/v1.0/<task>"``
  name the shipped files (used by :func:`sarl_marl.safelife.level_sets.make_level_source`).

``$SAFELIFE_LEVELS`` (a folder of ``<task>.npz``), when set, is looked in first, so a
user can point every consumer at another copy.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

__all__ = ["BENCHMARK_TASKS", "PREFIXES", "benchmark_path", "resolve_spec", "shipped_dir"]

#: tasks with a SafeLife v1.0 benchmark file (100 levels each)
BENCHMARK_TASKS = (
    "append-dynamic",
    "append-spawn",
    "append-still",
    "navigation",
    "prune-dynamic",
    "prune-spawn",
    "prune-still",
    "prune-still-hard",
)
#: spellings of a benchmark level spec: ``<prefix><task>``
PREFIXES = ("v1.0/", "benchmarks/v1.0/")


def shipped_dir() -> Path:
    """The package's folder of the eight archives."""
    return Path(str(resources.files("sarl_marl.safelife") / "levels" / "v1.0"))


def benchmark_path(task: str) -> Path | None:
    """The v1.0 archive of ``task``: ``$SAFELIFE_LEVELS/<task>.npz`` if that exists, else
    the shipped copy; ``None`` for a task without one (e.g. append-still-easy)."""
    if task not in BENCHMARK_TASKS:
        return None
    env = os.environ.get("SAFELIFE_LEVELS")
    if env and (Path(env) / f"{task}.npz").is_file():
        return Path(env) / f"{task}.npz"
    path = shipped_dir() / f"{task}.npz"
    if not path.is_file():  # a broken install, not a user error
        raise FileNotFoundError(f"the package's copy of the v1.0 {task} levels is missing: {path}")
    return path


def resolve_spec(spec: str) -> Path | None:
    """The file named by a ``"v1.0/<task>"`` spec; ``None`` if ``spec`` is not one.

    A spec with the prefix but an unknown task raises ``ValueError`` listing the tasks.
    """
    for prefix in PREFIXES:
        if spec.startswith(prefix):
            task = spec[len(prefix) :].removesuffix(".npz")
            path = benchmark_path(task)
            if path is None:
                raise ValueError(
                    f"level source {spec!r}: no v1.0 benchmark file for {task!r}; "
                    f"known: {', '.join(BENCHMARK_TASKS)}"
                )
            return path
    return None
