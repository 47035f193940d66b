"""On-disk caches are keyed by the code that fills them (``sarl_marl/safelife/_cache.py``).

* The level-set cache key follows the generator's source (``procgen/`` and everything it
  imports) and the config, not a hand-bumped number.
* numba's cache: a fresh interpreter compiles a probe function whose result comes from
  a helper module, the helper is edited, and the next interpreter must see the edit.
  With numba's own locator it would not: numba checks only the probe's own file.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from sarl_marl.safelife import _cache
from sarl_marl.safelife import level_sets as ls
from sarl_marl.safelife.procgen import load_config

PACKAGE = Path(_cache.__file__).resolve().parent


def _copy_engine(dest: Path) -> Path:
    """A copy of ``sarl_marl`` with only what importing the engine needs; its engine dir."""
    src = PACKAGE.parent
    (dest / "sarl_marl").mkdir(parents=True)
    # ``__init__`` imports ``_registration`` (pure stdlib). Without it here, the import
    # only worked where an editable install's finder supplied the checkout's copy.
    for name in ("__init__.py", "_atomic.py", "_registration.py"):
        shutil.copy2(src / name, dest / "sarl_marl" / name)
    shutil.copytree(PACKAGE, dest / "sarl_marl" / "safelife",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    return dest / "sarl_marl" / "safelife"


def _touch(path: Path, text: str = "\n# edited\n") -> None:
    path.write_text(path.read_text() + text)


def test_digests_follow_the_import_closure(tmp_path):
    root = _copy_engine(tmp_path)
    names = {
        p.relative_to(root).as_posix() for p in _cache.import_closure([root / "physics.py"], root)
    }
    assert {"physics.py", "cells.py", "streams.py", "_intrinsics.py", "gameoflife.py"} == names

    def digests():
        physics = _cache.source_digest(_cache.import_closure([root / "physics.py"], root), root)
        return physics, _cache.generator_digest(root)

    first = digests()
    assert first[1] == _cache.generator_digest()  # content and relative paths, not location
    _touch(root / "render.py")  # imported by neither
    assert digests() == first
    _touch(root / "procgen" / "layers.py")  # the generator only
    second = digests()
    assert second[0] == first[0] and second[1] != first[1]
    _touch(root / "cells.py")  # imported by both, through other modules too
    third = digests()
    assert third[0] != second[0] and third[1] != second[1]


def test_test_set_cache_is_keyed_by_generator_source_and_config(tmp_path, monkeypatch):
    cfg = load_config("append-still")
    key = ls.test_set_key(cfg)
    assert key != ls.test_set_key(load_config({**cfg.params, "min_performance": 0.25}))
    ls.test_set("append-still", n=2, cache=tmp_path)
    assert [p.name for p in tmp_path.glob("*.npz")] == [
        f"append-still-test2-s{ls.TEST_SET_SEED}-{key}.npz"
    ]
    monkeypatch.setattr(ls, "generator_digest", lambda: "an-edited-generator")
    assert ls.test_set_key(cfg) != key
    ls.test_set("append-still", n=2, cache=tmp_path)  # not the old file: a new one
    assert len(list(tmp_path.glob("*.npz"))) == 2


_PROBE = """
import numba
from . import _probe_helper as helper


@numba.njit(cache=True)
def value():
    return helper.K
"""

_RUN = """
import json
from sarl_marl.safelife import _probe
v = _probe.value()
st = _probe.value.stats
print(json.dumps({"value": v, "hits": sum(st.cache_hits.values()), "path": st.cache_path}))
"""


def test_stale_numba_machine_code_cannot_run(tmp_path):
    root = _copy_engine(tmp_path / "src")
    (root / "_probe.py").write_text(_PROBE)
    (root / "_probe_helper.py").write_text("K = 1\n")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update(PYTHONPATH=str(tmp_path / "src"), SARL_MARL_CACHE=str(tmp_path / "cache"))

    def run() -> dict:
        out = subprocess.run([sys.executable, "-c", _RUN], env=env, cwd=tmp_path,
                             capture_output=True, text=True, check=True)  # fmt: skip
        return json.loads(out.stdout)

    first, second = run(), run()
    assert first["value"] == second["value"] == 1
    assert first["hits"] == 0 and second["hits"] == 1  # the cache is on and used
    (root / "_probe_helper.py").write_text("K = 2\n")  # only the helper changes
    third = run()
    assert third["value"] == 2, "the cached machine code of the old helper ran"
    assert third["hits"] == 0 and third["path"] != first["path"]
    assert Path(first["path"]).is_relative_to(tmp_path / "cache" / "numba")  # $SARL_MARL_CACHE
