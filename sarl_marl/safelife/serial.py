"""Plain-data forms of game state, for checkpoints that are loaded without pickle.

Everything becomes numpy arrays, ints, floats, strings, lists and dicts; generators
and seed sequences become their numpy state, levels their stored fields.

Loading never trusts the data: a checkpoint is a file anyone can write, and the
engine's compiled kernels index boards with the locations and counts it holds, without
bounds checks. :func:`validate_game_state` checks every field's kind, dtype, shape and
values (locations inside the board, exit counts within their arrays, cell codes, point
magnitudes, generator and seed states, level indices) and builds everything new
*before* anything is written; :func:`load_game_state` then applies it. A bad field
raises ``ValueError`` naming it, and the state is left as it was.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import cells as c
from .engine import GameState
from .level import MAX_POINTS, Level, level_from_record
from .streams import RandomStreams

_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")
#: the largest ``pool_size`` a restored SeedSequence may ask for (numpy's default is 4)
MAX_POOL_SIZE = 64
PHYSICS_MODES = ("auto", "safelife")


def generator_state(gen: np.random.Generator | None) -> dict | None:
    return None if gen is None else gen.bit_generator.state


def generator_from(
    state: dict | None, what: str = "env state: generator"
) -> np.random.Generator | None:
    """A Generator from :func:`generator_state` output (None stays None); ValueError if bad."""
    if state is None:
        return None
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in _BIT_GENERATORS:
        raise ValueError(f"{what}: unknown bit generator {name!r}; known: {_BIT_GENERATORS}")
    bg = getattr(np.random, name)()
    try:
        bg.state = state
    except (TypeError, ValueError, KeyError, IndexError, OverflowError) as err:
        raise ValueError(f"{what}: malformed {name} state ({err})") from err
    return np.random.Generator(bg)


def seedseq_state(seq: np.random.SeedSequence | None) -> dict | None:
    if seq is None:
        return None
    return {
        "entropy": seq.entropy if not isinstance(seq.entropy, np.ndarray) else seq.entropy.tolist(),
        "spawn_key": list(seq.spawn_key),
        "pool_size": int(seq.pool_size),
        "n_children_spawned": int(seq.n_children_spawned),
    }


def _count(value, what: str, high: int | None = None) -> int:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    if not ok or value < 0 or (high is not None and value > high):
        span = f"0..{high}" if high is not None else ">= 0"
        raise ValueError(f"{what} must be an integer {span}, got {value!r}")
    return int(value)


def seedseq_from(
    state: dict | None, what: str = "env state: seed sequence"
) -> np.random.SeedSequence | None:
    """A SeedSequence from :func:`seedseq_state` output (None stays None); ValueError if bad."""
    if state is None:
        return None
    if not isinstance(state, dict) or set(state) != {"entropy", "spawn_key", "pool_size",
                                                      "n_children_spawned"}:  # fmt: skip
        raise ValueError(f"{what}: malformed ({state!r})")
    ent, key = state["entropy"], state["spawn_key"]
    for x in ent if isinstance(ent, list) else [ent]:
        _count(x, f"{what}: entropy")
    if not isinstance(key, list | tuple):
        raise ValueError(f"{what}: spawn_key must be a list of integers >= 0, got {key!r}")
    for x in key:
        _count(x, f"{what}: spawn_key entry")
    return np.random.SeedSequence(
        ent,
        spawn_key=tuple(int(x) for x in key),
        pool_size=_count(state["pool_size"], f"{what}: pool_size", MAX_POOL_SIZE),
        n_children_spawned=_count(state["n_children_spawned"], f"{what}: n_children_spawned",
                                  2**32 - 1),  # numpy keeps it in 32 bits
    )


def level_state(level: Level) -> dict[str, Any]:
    d = {k: np.asarray(v) for k, v in level.to_dict().items()}
    d["class"] = str(level.class_name)
    d["agent_names"] = list(level.agent_names)
    d["name"] = level.name
    return d


def level_from(state: dict[str, Any], what: str = "env state: level") -> Level:
    """A Level from :func:`level_state` output (validated as every level is)."""
    if not isinstance(state, dict):
        raise ValueError(f"{what}: malformed ({type(state).__name__})")
    name = state.get("name", "")
    if not isinstance(name, str):
        raise ValueError(f"{what}: name must be a string, got {name!r}")
    try:
        return level_from_record(state, name)
    except ValueError as err:
        raise ValueError(f"{what}: {err}") from err


def arrays(obj, names) -> dict[str, np.ndarray]:
    return {n: np.array(getattr(obj, n)) for n in names}


def checked_arrays(obj, state: dict, names, what: str, free_shape=()) -> dict[str, np.ndarray]:
    """Copies of ``state[n]`` for each of ``names``: arrays with the dtype (and shape, except
    for ``free_shape``) of ``obj.<n>``; ValueError naming the first field that is not."""
    if not isinstance(state, dict):
        raise ValueError(f"env state: {what} is {type(state).__name__}, expected a mapping")
    out = {}
    for n in names:
        if n not in state:
            raise ValueError(f"env state: {what} lacks field {n!r}")
        cur, val = getattr(obj, n), state[n]
        if not isinstance(val, np.ndarray):
            raise ValueError(f"env state: {what}.{n} is {type(val).__name__}, expected an array")
        same_shape = val.shape == cur.shape or (n in free_shape and val.ndim == cur.ndim)
        if not same_shape or val.dtype != cur.dtype:
            raise ValueError(
                f"env state: {what}.{n} is {val.dtype}{val.shape}, expected {cur.dtype}{cur.shape}"
            )
        out[n] = val.copy()
    return out


def check_range(arr: np.ndarray, what: str, low, high) -> None:
    """Every value of ``arr`` in ``[low, high]`` (NaN fails)."""
    if arr.size and not ((arr >= low) & (arr <= high)).all():
        raise ValueError(f"env state: {what} has values outside [{low}, {high}]")


def check_locations(locs: np.ndarray, shape: tuple[int, int], what: str) -> None:
    """``(..., 2)`` (row, col) pairs inside a board of ``shape``."""
    if locs.shape[-1:] != (2,):
        raise ValueError(f"env state: {what} must hold (row, col) pairs, got shape {locs.shape}")
    check_range(locs[..., 0], f"{what} (rows)", 0, shape[0] - 1)
    check_range(locs[..., 1], f"{what} (columns)", 0, shape[1] - 1)


def check_cells(board: np.ndarray, what: str) -> None:
    if (board & c.UNUSED_BIT).any():
        raise ValueError(f"env state: {what} has cells with the unused bit 14 (0x4000) set")


_STATE_ARRAYS = (
    "board", "goals", "agent_locs", "exit_locs", "n_exits", "exit_mask", "num_steps",
    "spawn_prob", "min_performance", "points_table", "initial_board", "initial_counts",
    "counts", "available", "required", "points", "active", "static_goals", "gol",
)  # fmt: skip


def game_state_dict(state: GameState) -> dict[str, Any]:
    """Everything of a :class:`GameState`, as plain data (levels stored once each)."""
    uniq: dict[int, int] = {}
    levels = []
    for lv in state.levels:
        if id(lv) not in uniq:
            uniq[id(lv)] = len(levels)
            levels.append(level_state(lv))
    st = state.streams
    return {
        **arrays(state, _STATE_ARRAYS),
        "physics_mode": state.physics_mode,
        "levels": levels,
        "level_index": np.array([uniq[id(lv)] for lv in state.levels], np.int64),
        "streams": {"generators": [generator_state(g) for g in st.generators]},
    }


def _check_values(new: dict[str, np.ndarray], max_steps: int | None) -> None:
    """The values of a game state's arrays (shapes and dtypes already checked)."""
    h, w = new["board"].shape[1:]
    for n in ("board", "goals", "initial_board"):
        check_cells(new[n], f"game state.{n}")
    check_locations(new["agent_locs"], (h, w), "game state.agent_locs")
    exits = new["exit_locs"]
    if exits.shape[0] != new["board"].shape[0] or exits.shape[1] < 1:
        raise ValueError(f"env state: game state.exit_locs has shape {exits.shape}, "
                         "expected (B, E >= 1, 2)")  # fmt: skip
    check_locations(exits, (h, w), "game state.exit_locs")
    check_range(new["n_exits"], "game state.n_exits", 0, exits.shape[1])
    check_range(new["num_steps"], "game state.num_steps", 0, max_steps or np.iinfo(np.int64).max)
    check_range(new["spawn_prob"], "game state.spawn_prob", 0.0, 1.0)
    check_range(new["min_performance"], "game state.min_performance", -1.0, 1.0)
    check_range(new["points_table"], "game state.points_table", -MAX_POINTS, MAX_POINTS)
    for n in ("initial_counts", "counts"):
        check_range(new[n], f"game state.{n}", 0, h * w)
        check_range(new[n].sum(axis=(1, 2)), f"game state.{n} (per board)", 0, h * w)
    bound = 2 * MAX_POINTS * h * w + 1  # |points|, |available| of any valid board
    check_range(new["available"], "game state.available", -bound, bound)
    check_range(new["points"], "game state.points", -bound, bound)
    check_range(new["required"], "game state.required", 0, bound)
    check_range(new["static_goals"], "game state.static_goals", -1, 1)


def validate_game_state(
    state: GameState, data: Any, max_steps: int | None = None
) -> dict[str, Any]:
    """Check :func:`game_state_dict` output ``data`` against ``state`` (same batch size,
    board shape and agents) and return what :func:`apply_game_state` sets; ``state`` is
    not touched. ``max_steps`` bounds ``num_steps`` (the env's time limit)."""
    if not isinstance(data, dict):
        raise ValueError(f"env state: game state is {type(data).__name__}, expected a mapping")
    for key in ("physics_mode", "levels", "level_index", "streams"):
        if key not in data:
            raise ValueError(f"env state: game state lacks field {key!r}")
    new: dict[str, Any] = checked_arrays(state, data, _STATE_ARRAYS, "game state",
                                         free_shape=("exit_locs",))  # fmt: skip
    _check_values(new, max_steps)
    mode = data["physics_mode"]
    if not isinstance(mode, str) or mode not in PHYSICS_MODES:
        raise ValueError(f"env state: game state.physics_mode must be one of {PHYSICS_MODES}, "
                         f"got {mode!r}")  # fmt: skip
    new["physics_mode"] = mode
    new["levels"] = _levels(state, data["levels"], data["level_index"])
    new["streams"] = _streams(state, data["streams"])
    return new


def _levels(state: GameState, saved: Any, index: Any) -> list[Level]:
    if not isinstance(saved, list) or not saved:
        raise ValueError("env state: game state.levels must be a non-empty list")
    levels = [level_from(d, f"env state: game state.levels[{i}]") for i, d in enumerate(saved)]
    shape, na = state.board.shape[1:], state.num_agents
    for i, lv in enumerate(levels):
        if lv.shape != shape or len(lv.agent_locs) != na:
            raise ValueError(f"env state: game state.levels[{i}] is {lv.shape} with "
                             f"{len(lv.agent_locs)} agents; this env plays {shape} with {na}")  # fmt: skip
    if not isinstance(index, np.ndarray) or index.dtype.kind not in "iu":
        raise ValueError("env state: game state.level_index must be an integer array")
    if index.shape != (state.batch_size,):
        raise ValueError(f"env state: game state.level_index has shape {index.shape}, "
                         f"expected ({state.batch_size},)")  # fmt: skip
    check_range(index, "game state.level_index", 0, len(levels) - 1)
    return [levels[i] for i in index.tolist()]


def _streams(state: GameState, saved: Any) -> RandomStreams:
    if not isinstance(saved, dict) or "generators" not in saved:
        raise ValueError("env state: game state.streams must be a mapping with 'generators'")
    if "buf" in saved:  # the older format, whose generators ran ahead of a draw buffer
        raise ValueError(
            "env state: saved by an earlier sarl_marl whose random streams drew ahead; "
            "it cannot be resumed exactly"
        )
    gens = saved["generators"]
    if not isinstance(gens, list) or len(gens) != state.batch_size:
        raise ValueError(f"env state: game state.streams needs {state.batch_size} generators")
    out = [generator_from(g, f"env state: game state.streams[{b}]") for b, g in enumerate(gens)]
    if any(g is None for g in out):
        raise ValueError("env state: game state.streams: every board needs a generator")
    return RandomStreams(out)


def apply_game_state(state: GameState, new: dict[str, Any]) -> None:
    """Write :func:`validate_game_state` output into ``state``."""
    for n, value in new.items():
        setattr(state, n, value)


def load_game_state(state: GameState, data: Any, max_steps: int | None = None) -> None:
    """Restore ``state`` (same batch size, board shape and agents) from :func:`game_state_dict`
    output: everything is validated first, so a bad field leaves ``state`` unchanged."""
    apply_game_state(state, validate_game_state(state, data, max_steps))
