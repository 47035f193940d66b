"""``python tests/fuzz_child.py MODE EXAMPLES``: fuzz campaigns that could crash the process
(a bad value reaching the unchecked kernels segfaults), so test_bad_input.py runs them here.

Modes: ``state`` (every field of a real env ``state_dict`` mutated in turn, then random
mutations), ``levels`` (fields and bytes of level files) and ``configs`` (procgen
configs). Every candidate must raise ``ValueError`` naming the field and leave the env
as it was, or be accepted and then play without error. ``EXAMPLES`` sets the number of
random (hypothesis) examples. Prints JSON: ``{"checked", "accepted", "failures"}``.
"""

from __future__ import annotations

import copy
import io
import json
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sarl_marl.parallel_env import SafeLifeParallelEnv
from sarl_marl.safelife import engine
from sarl_marl.safelife.level import Level, load_levels, save_level
from sarl_marl.safelife.procgen import generate, load_config
from sarl_marl.safelife.procgen.config import load_defaults, merge_onto_defaults

ROOT = Path(__file__).resolve().parents[1]
TMP = Path(tempfile.mkdtemp(prefix="sarl-fuzz-"))
V1 = ROOT / "sarl_marl" / "safelife" / "levels" / "v1.0" / "prune-still.npz"
RESULT: dict[str, Any] = {"checked": 0, "accepted": 0, "failures": []}
#: keys of numpy's generator states and of the plain-data top level: named by a parent
_INNER = {"game", "state", "inc", "has_uint32", "uinteger", "bit_generator", "key", "pos",
          "has_gauss", "gauss", "counter", "buffer", "buffer_pos"}  # fmt: skip


def fail(where: Any, what: str, err: BaseException | None = None) -> None:
    RESULT["failures"].append({"where": str(where), "what": what, "error": repr(err)[:300]})


def settings_for(examples: int):
    return settings(max_examples=examples, derandomize=True, database=None, deadline=None,
                    suppress_health_check=list(HealthCheck))  # fmt: skip


# --- values -----------------------------------------------------------------------------

ODD = [None, "x", 1.5, -1, 2**70, [], {}, True, float("nan")]


def array_variants(v: np.ndarray) -> list:
    """Other dtypes and shapes, and extreme values, of an array (those numpy can make)."""
    makers = [lambda: v.astype(np.float64), lambda: v.astype(np.int32), lambda: v[None],
              lambda: np.zeros((0,), v.dtype), lambda: v.reshape(-1)[:-1]]  # fmt: skip
    if v.dtype == bool:
        makers.append(lambda: ~v)
    elif v.dtype.kind in "iu":
        info = np.iinfo(v.dtype)
        for x in (info.max, info.min, 10**4, -1):
            makers.append(lambda x=x: np.full_like(v, x))
    elif v.dtype.kind == "f":
        for x in (np.nan, np.inf, -np.inf, 1e300, -1.0):
            makers.append(lambda x=x: np.full_like(v, x))
    out = []
    for make in makers:
        try:
            out.append(make())
        except (ValueError, TypeError, OverflowError):
            pass
    return out


def variants(v: Any) -> list:
    if isinstance(v, np.ndarray):
        return array_variants(v) + ODD[:4]
    if isinstance(v, bool):
        return [not v, None, 1]
    if isinstance(v, int):
        return [-1, 2**63, 10**18, 1.0, "1", None]
    if isinstance(v, float):
        return [float("nan"), float("inf"), 1e300, -1e300, "0.5", None]
    if isinstance(v, str):
        return ["", "bogus", 1, None]
    return ODD


def leaves(obj: Any, path: tuple = ()) -> list[tuple]:
    """Paths of every dict key (each is also deleted) and list item, depth first."""
    if isinstance(obj, dict):
        out = [path + (k,) for k in obj]
        return out + [p for k, v in obj.items() for p in leaves(v, path + (k,))]
    if isinstance(obj, list):
        out = [path + (i,) for i in range(len(obj))]
        return out + [p for i, v in enumerate(obj) for p in leaves(v, path + (i,))]
    return []


def get(obj, path):
    for k in path:
        obj = obj[k]
    return obj


DELETE = object()


def put(obj, path, value):
    """A copy of ``obj`` with ``path`` set to ``value`` (removed for :data:`DELETE`)."""
    obj = copy.deepcopy(obj)
    parent = get(obj, path[:-1])
    if value is not DELETE:
        parent[path[-1]] = value
    elif isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent.pop(path[-1])
    return obj


def equal(a, b) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    return a == b or (a != a and b != b)


# --- state dicts ----------------------------------------------------------------------------


def names_field(msg: str, path: tuple) -> bool:
    tokens = [k for k in path if isinstance(k, str) and k not in _INNER]
    return not tokens or any(t in msg for t in tokens)


def play(env, steps: int = 6) -> None:
    """Steps with every action; a refused step (episode over) is reset and goes on."""
    for t in range(steps):
        if not env.agents:
            env.reset()
        try:
            env.step({a: (t + i) % 9 for i, a in enumerate(env.agents)})
        except ValueError:
            env.reset()


def try_state(env, base: dict, path: tuple, value) -> None:
    RESULT["checked"] += 1
    before = env.state_dict()
    try:
        env.load_state_dict(put(base, path, value))
    except ValueError as err:
        if not names_field(str(err), path):
            fail(path, f"message does not name the field: {err}")
        if not equal(env.state_dict(), before):
            fail(path, "a refused state changed the env")
        return
    except Exception as err:
        fail(path, f"{type(value).__name__} value raised {type(err).__name__}", err)
        return
    RESULT["accepted"] += 1
    try:
        play(env)
        env.load_state_dict(base)
    except Exception as err:
        fail(path, "accepted state did not play", err)
        env.load_state_dict(base)


def fuzz_state(examples: int) -> None:
    env = SafeLifeParallelEnv(seed=0)
    env.reset(seed=0)
    play(env, 5)
    base = env.state_dict()
    paths = leaves(base)
    for path in paths:
        for value in [DELETE, *variants(get(base, path))]:
            try_state(env, base, path, value)

    @settings_for(examples)
    @given(st.sampled_from(paths), st.data())
    def random_mutation(path, data):
        old = get(base, path)
        if isinstance(old, np.ndarray) and old.size:
            new = old.copy()
            flat = new.reshape(-1)
            k = data.draw(st.integers(0, flat.size - 1))
            info = np.iinfo(old.dtype) if old.dtype.kind in "iu" else None
            if info is not None:
                flat[k] = data.draw(st.integers(int(info.min), int(info.max)))
            elif old.dtype.kind == "f":
                flat[k] = data.draw(st.floats(allow_nan=True, allow_infinity=True))
            else:
                flat[k] = not flat[k]
        else:
            new = data.draw(st.one_of(st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=3),
                                      st.none(), st.booleans()))  # fmt: skip
        try_state(env, base, path, new)

    random_mutation()


# --- level files ---------------------------------------------------------------------------


def level_records() -> list[dict]:
    """An old-format record (v1.0 archive) and a new-format one (generated)."""
    with np.load(V1) as data:
        rec = data["levels"][0]
        old = {k: np.asarray(rec[k]) for k in rec.dtype.names if k != "name"}
    new = {k: np.asarray(v) for k, v in generate("prune-still", 1)[0].to_dict().items()}
    return [old, new]


def save_record(record: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **record)
    return buf.getvalue()


def try_level_bytes(data: bytes, where: str) -> None:
    RESULT["checked"] += 1
    path = TMP / "level.npz"
    path.write_bytes(data)
    try:
        levels = load_levels(path)
    except ValueError:
        return
    except Exception as err:
        fail(where, "load_levels raised another kind", err)
        return
    finally:
        path.unlink(missing_ok=True)
    RESULT["accepted"] += 1
    for lv in levels:
        try:
            play_level(lv)
        except Exception as err:
            fail(where, "accepted level did not play", err)


def play_level(lv: Level) -> None:
    st_ = engine.init_state([lv], [0])
    from sarl_marl.safelife.observe import observe

    for t in range(5):
        engine.step(st_, np.full((1, len(lv.agent_locs)), t % 9, np.int64))
        observe(st_, (5, 5))
    back = load_levels(save_level(lv, TMP / "roundtrip.npz"))[0]
    if not back.equals(lv):
        raise AssertionError("save/load round trip changed the level")


def fuzz_levels(examples: int) -> None:
    records = level_records()
    for i, rec in enumerate(records):
        for key in list(rec):
            for value in [DELETE, *variants(rec[key])]:
                mutated = put(rec, (key,), value)
                if any(v is None or isinstance(v, dict) for v in mutated.values()):
                    continue  # not storable in an .npz
                try:
                    data = save_record({k: np.asarray(v) for k, v in mutated.items()})
                except (ValueError, TypeError, OverflowError):
                    continue
                try_level_bytes(data, f"record {i}.{key} = {value!r:.40}")
    raw = [save_record(r) for r in records] + [V1.read_bytes()]

    @settings_for(examples)
    @given(st.sampled_from(range(len(raw))), st.lists(st.tuples(st.integers(0), st.integers(0, 255)),
                                                     min_size=1, max_size=8))  # fmt: skip
    def flipped(which, flips):
        data = bytearray(raw[which])
        for pos, byte in flips:
            data[pos % len(data)] = byte
        try_level_bytes(bytes(data), f"file {which} bytes {flips}")

    flipped()

    fills = [0, 1, 2, 122, 70000, -65536, 2**62, -(2**63), 2**64 - 1, 16.9, np.nan, np.inf]

    @settings_for(examples)
    @given(st.sampled_from(range(len(records))), st.data())
    def field(which, data):
        rec = records[which]
        key = data.draw(st.sampled_from(sorted(rec)))
        shape = data.draw(st.sampled_from([(), (2,), (1, 2), (26, 26), (3, 3), (1, 8, 9)]))
        dtype = data.draw(st.sampled_from(["i8", "u2", "u8", "f8", "i2", "U3", "?"]))
        fill = data.draw(st.sampled_from(fills))
        try:
            with np.errstate(invalid="ignore", over="ignore"):
                value = np.full(shape, fill).astype(dtype)
        except (OverflowError, ValueError, TypeError):
            return
        try_level_bytes(save_record({**rec, key: value}), f"record {which}.{key} = {fill} {dtype}{shape}")

    field()


# --- procgen configs ------------------------------------------------------------------------

SMALL = 40 * 40  # generate (and play) accepted configs up to this many cells


def try_config(data: Any, where: str) -> None:
    RESULT["checked"] += 1
    try:
        cfg = load_config(data)
    except ValueError:
        return
    except Exception as err:
        fail(where, "load_config raised another kind", err)
        return
    RESULT["accepted"] += 1
    shape = cfg.params.get("board_shape")
    if not isinstance(shape, list) or shape[0] * shape[1] > SMALL:
        return
    try:
        lv, _ = generate(cfg, 3)
        play_level(lv)
    except ValueError:
        pass  # what only resolves at generation may still be refused, with a ValueError
    except Exception as err:
        fail(where, "an accepted config did not generate and play", err)


def fuzz_configs(examples: int) -> None:
    base = {"board_shape": [12, 12], "later_regions": {"choices": ["meadow", "spawner"]},
            "agents": ["agent0"], "partitioning": {"min_regions": 1, "max_regions": 2}}  # fmt: skip
    full = merge_onto_defaults(base, load_defaults())
    full["named_regions"] = {k: full["named_regions"][k] for k in ("meadow", "spawner", "rubble")}
    paths = [p for p in leaves(full) if p[0] != "agent_types" or len(p) < 4]
    values = st.one_of(st.none(), st.booleans(), st.integers(-(2**65), 2**65),
                       st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
                       st.lists(st.integers(-5, 300), max_size=3),
                       st.sampled_from([{"choices": []}, {"uniform": [1, 0]}, {"choices": [1],
                                        "weights": [float("nan")]}, "99", [8.5, 8]]))  # fmt: skip

    @settings_for(examples)
    @given(st.sampled_from(paths), values, st.sampled_from([0, 0.5, 1, 2, -1, 3]), st.booleans())
    def mutated(path, value, factor, nearby):
        old = get(full, path)
        if nearby and isinstance(old, int | float) and not isinstance(old, bool):
            value = type(old)(old * factor)  # often still valid: reaches generation
        try_config(put(full, path, value), f"{path} = {value!r:.60}")

    mutated()
    for text in ("board_shape: .nan\n", "min_performance: .nan\n", "!!python/object/apply:os.system [x]",
                 "board_shape: !!python/tuple [26, 26]\n", "later_regions: [unclosed\n"):  # fmt: skip
        path = TMP / "config.yaml"
        path.write_text(text)
        try_config(str(path), text)


if __name__ == "__main__":
    mode, n = sys.argv[1], int(sys.argv[2])
    try:
        {"state": fuzz_state, "levels": fuzz_levels, "configs": fuzz_configs}[mode](n)
    finally:
        shutil.rmtree(TMP, ignore_errors=True)
    print(json.dumps(RESULT))
