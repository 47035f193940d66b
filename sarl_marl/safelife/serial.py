"""Plain-data forms of game state, for checkpoints that are loaded without pickle.

Everything becomes numpy arrays, ints, floats, strings, lists and dicts; generators
and seed sequences become their numpy state, levels their stored fields. Loading
checks the kinds it accepts and raises ``ValueError`` naming what is wrong.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .engine import GameState
from .level import Level, level_from_record
from .streams import RandomStreams

_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def generator_state(gen: np.random.Generator | None) -> dict | None:
    return None if gen is None else gen.bit_generator.state


def generator_from(state: dict | None) -> np.random.Generator | None:
    if state is None:
        return None
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in _BIT_GENERATORS:
        raise ValueError(f"env state: unknown bit generator {name!r}")
    bg = getattr(np.random, name)()
    bg.state = state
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


def seedseq_from(state: dict | None) -> np.random.SeedSequence | None:
    if state is None:
        return None
    try:
        return np.random.SeedSequence(
            state["entropy"],
            spawn_key=tuple(state["spawn_key"]),
            pool_size=state["pool_size"],
            n_children_spawned=state["n_children_spawned"],
        )
    except (KeyError, TypeError) as err:
        raise ValueError(f"env state: bad seed sequence {state!r}") from err


def level_state(level: Level) -> dict[str, Any]:
    d = {k: np.asarray(v) for k, v in level.to_dict().items()}
    d["class"] = str(level.class_name)
    d["agent_names"] = list(level.agent_names)
    d["name"] = level.name
    return d


def level_from(state: dict[str, Any]) -> Level:
    return level_from_record(state, state.get("name", ""))


def arrays(obj, names) -> dict[str, np.ndarray]:
    return {n: np.array(getattr(obj, n)) for n in names}


def restore_arrays(obj, state: dict, names, what: str, free_shape=()) -> None:
    """Set ``obj.<n>`` from ``state[n]``; dtypes (and shapes, except ``free_shape``) must match."""
    for n in names:
        if n not in state:
            raise ValueError(f"env state: {what} lacks field {n!r}")
        cur = getattr(obj, n)
        val = np.asarray(state[n])
        bad_shape = val.shape != cur.shape and n not in free_shape
        if isinstance(cur, np.ndarray) and (bad_shape or val.dtype != cur.dtype):
            raise ValueError(
                f"env state: {what}.{n} is {val.dtype}{val.shape}, expected {cur.dtype}{cur.shape}"
            )
        setattr(obj, n, val.copy())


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


def load_game_state(state: GameState, data: dict[str, Any]) -> None:
    """Restore ``state`` (same batch size, board shape and agents) from :func:`game_state_dict`."""
    try:
        restore_arrays(state, data, _STATE_ARRAYS, "game state", free_shape=("exit_locs",))
        levels = [level_from(d) for d in data["levels"]]
        state.levels = [levels[i] for i in np.asarray(data["level_index"])]
        state.physics_mode = str(data["physics_mode"])
        s = data["streams"]
        if "buf" in s:  # the older format, whose generators ran ahead of a draw buffer
            raise ValueError(
                "env state: saved by an earlier sarl_marl whose random streams drew ahead; "
                "it cannot be resumed exactly"
            )
        streams = RandomStreams([generator_from(g) for g in s["generators"]])
    except (KeyError, TypeError, IndexError) as err:
        raise ValueError(f"env state: malformed game state ({err!r})") from err
    if len(streams) != state.batch_size or len(state.levels) != state.batch_size:
        raise ValueError("env state: batch size differs from this env's")
    state.streams = streams
