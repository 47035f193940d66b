"""On-disk caches keyed by the code that fills them, so stale results cannot be read.

Two caches live under :func:`cache_dir`:

* ``levels/``: the fixed test sets (:func:`level_sets.test_set`), keyed by
  :func:`generator_digest` (the generator's source), the config and numpy's version;
* ``numba/``: the machine code of ``@numba.njit(cache=True)`` functions. numba keys its
  cache on the file of the cached function alone, so after an edit of a helper module
  it would go on running the callers' old code. :func:`install_numba_cache` makes it
  keep each engine module's cache in ``numba/<module path>-<digest>/``, where the digest
  covers the module and every engine module it imports, directly or not
  (:func:`import_closure`): an edit anywhere in that closure picks a new folder and the
  module's functions compile afresh.

``$SARL_MARL_CACHE`` moves both (default ``$XDG_CACHE_HOME/sarl_marl``, else
``~/.cache/sarl_marl``); ``$NUMBA_CACHE_DIR``, when set, holds the numba part instead,
as ``$NUMBA_CACHE_DIR/sarl_marl``. Folders of older code are never read again; deleting
the cache at any time is safe. ``$NUMBA_CACHE_LOCATOR_CLASSES`` (numba's own override)
bypasses this locator. Standard library and numba only: this module is imported first
by the engine package, before any function is compiled.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import tempfile
from collections.abc import Iterable
from pathlib import Path

from numba.core import caching
from numba.core import config as numba_config

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGE = __package__ or "sarl_marl.safelife"
_DEPTH = PACKAGE.count(".") + 1  # components of the package name
# ``from X import names`` (names may be a parenthesised list over several lines) or
# ``import X``; a docstring line that looks like an import also counts, which can only
# add files to a closure, never drop one.
_IMPORT = re.compile(
    r"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)|import[ \t]+([^\n]+))",
    re.M,
)
_TEXT: dict[tuple[Path, int, int], bytes] = {}


def cache_dir() -> Path:
    """``$SARL_MARL_CACHE``, else ``$XDG_CACHE_HOME/sarl_marl``, else ``~/.cache/sarl_marl``."""
    env = os.environ.get("SARL_MARL_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "sarl_marl"


def _read(path: Path) -> bytes:
    st = path.stat()
    key = (path, st.st_mtime_ns, st.st_size)
    if key not in _TEXT:
        _TEXT[key] = path.read_bytes()
    return _TEXT[key]


def _module_files(root: Path, parts: tuple[str, ...], names: str) -> set[Path]:
    """The files of ``from <parts> import <names>``: the submodules named, and the module
    itself when some name is not a submodule (or none is given)."""
    base = root.joinpath(*parts)
    found: set[Path] = set()
    module_needed = False
    for item in names.strip("() \t\n").replace("\n", " ").split(","):
        words = item.split()
        if not words:
            continue
        subs = (base / f"{words[0]}.py", base / words[0] / "__init__.py")
        sub = next((p for p in subs if words[0].isidentifier() and p.is_file()), None)
        if sub is None:
            module_needed = True
        else:
            found.add(sub)
    if module_needed or not found:
        mod = next(
            (p for p in (base.with_suffix(".py"), base / "__init__.py") if p.is_file()), None
        )
        found |= {mod} if mod else set()
    return found


def _imports(path: Path, root: Path) -> set[Path]:
    """Files of the package at ``root`` that the module ``path`` imports (one level)."""
    here = path.parent.relative_to(root).parts
    out: set[Path] = set()
    for src, names, plain in _IMPORT.findall(_read(path).decode("utf-8", "replace")):
        if plain:
            for item in plain.split(","):
                mod = item.split()[0] if item.split() else ""
                if mod == PACKAGE or mod.startswith(PACKAGE + "."):
                    out |= _module_files(root, tuple(mod.split(".")[_DEPTH:]), "")
            continue
        if src.startswith("."):
            up = len(src) - len(src.lstrip(".")) - 1
            if up > len(here):
                continue  # above the package: not engine code
            parts = (*here[: len(here) - up], *[p for p in src.lstrip(".").split(".") if p])
        elif src == PACKAGE or src.startswith(PACKAGE + "."):
            parts = tuple(src.split(".")[_DEPTH:])
        else:
            continue
        out |= _module_files(root, parts, names)
    return out


def import_closure(files: Iterable[Path], root: Path = PACKAGE_DIR) -> list[Path]:
    """``files`` and every module of the package at ``root`` they import, transitively."""
    todo = [Path(f).resolve() for f in files]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo.extend(_imports(path, root.resolve()) - seen)
    return sorted(seen)


def source_digest(files: Iterable[Path], root: Path = PACKAGE_DIR) -> str:
    """SHA-256 (16 hex digits) over the relative paths and contents of ``files``."""
    h = hashlib.sha256()
    for path in sorted(Path(f).resolve() for f in files):
        rel = path.relative_to(root.resolve()).as_posix()
        h.update(f"{rel}\0{hashlib.sha256(_read(path)).hexdigest()}\n".encode())
    return h.hexdigest()[:16]


def generator_digest(root: Path = PACKAGE_DIR) -> str:
    """Digest of the level generator's source: ``procgen/`` and all it imports."""
    return source_digest(import_closure(sorted((root / "procgen").glob("*.py")), root), root)


def numba_cache_root() -> Path:
    """Where the engine's numba caches live (see the module docstring)."""
    if numba_config.CACHE_DIR:
        return Path(numba_config.CACHE_DIR) / "sarl_marl"
    return cache_dir() / "numba"


@functools.cache
def _module_folder(py_file: Path) -> Path:
    """``<module path>-<digest of its import closure>`` (once per module and process,
    like the module's own import)."""
    path = py_file.resolve()
    rel = path.relative_to(PACKAGE_DIR).with_suffix("")
    return rel.parent / f"{rel.name}-{source_digest(import_closure([path]))}"


class EngineCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba cache locator for engine modules: a folder per module and import-closure digest."""

    def __init__(self, py_func, py_file, root: Path | None = None) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str((root or numba_cache_root()) / _module_folder(Path(py_file)))

    def get_cache_path(self) -> str:
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(py_file).resolve().is_relative_to(PACKAGE_DIR):
            return None  # not ours: numba's own locators decide
        user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "")
        fallback = Path(tempfile.gettempdir()) / f"sarl_marl-numba-{user}"
        for root in (None, fallback):
            locator = cls(py_func, py_file, root)
            try:
                locator.ensure_cache_path()
                return locator
            except OSError:
                continue
        return None


def install_numba_cache() -> None:
    """Put :class:`EngineCacheLocator` first in numba's locator list (once)."""
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):
        raise RuntimeError(
            "this numba version's cache locators are not where sarl_marl expects them "
            "(numba.core.caching.CacheImpl._locator_classes); see sarl_marl/safelife/_cache.py"
        )
    if EngineCacheLocator not in classes:
        classes.insert(0, EngineCacheLocator)
