"""A core's plain-data state (checkpoints), checked in full before any of it is applied.

:func:`checked_state` validates and rebuilds everything of ``Core.state_dict`` output,
the game state through :func:`sarl_marl.safelife.serial.validate_game_state`, the
level streams through ``LevelStream.checked_state``, and the episode records, the
baselines and the shaping here; it changes nothing. :func:`apply_state` then sets it
all. So a crafted or damaged checkpoint raises ``ValueError`` naming the field and
leaves the env as it was, and no value reaches the compiled kernels unchecked.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._episodes import NOT_YET
from .safelife import serial

EP_ARRAYS = ("length", "raw", "ret", "side_effect", "t", "hist")
#: the episode arrays of the shared-board core (no shaping history)
SHARED_EP_ARRAYS = ("length", "raw", "ret", "side_effect")
_KEYS = ("game", "episode", "over", "level_seeds", "streams")
_CHANNEL_KEYS = ("baselines", "shaping")  # cores with reward channels (not the shared board)


def checked_state(core, data: Any, ep_arrays=EP_ARRAYS) -> dict[str, Any]:
    """``state_dict`` output of ``core`` (a per-copy or a shared-board core), validated and
    rebuilt; changes nothing."""
    if not isinstance(data, dict):
        raise ValueError(f"env state: malformed ({type(data).__name__}, expected a mapping)")
    channels = hasattr(core, "baselines")
    missing = [k for k in _KEYS + (_CHANNEL_KEYS if channels else ()) if k not in data]
    if missing:
        raise ValueError(f"env state: malformed (lacks {missing})")
    n, shape = core.N, core.state.board.shape[1:]
    over, seeds, streams = data["over"], data["level_seeds"], data["streams"]
    if not isinstance(over, np.ndarray) or over.dtype != bool or over.shape != (n,):
        raise ValueError(f"env state: over must be a ({n},) bool array")
    if not isinstance(seeds, list) or len(seeds) != n:
        raise ValueError(f"env state: level_seeds must list {n} seed sequences")
    if not isinstance(streams, list) or len(streams) != n:
        raise ValueError(f"env state: streams must list {n} level streams")
    if channels and not isinstance(data["shaping"], dict):
        raise ValueError("env state: shaping must be a mapping")
    level_seeds = [
        serial.seedseq_from(s, f"env state: level_seeds[{i}]") for i, s in enumerate(seeds)
    ]
    if any(s is None for s in level_seeds):
        raise ValueError("env state: level_seeds has a missing seed sequence")
    out = {
        "game": serial.validate_game_state(core.state, data["game"], core.time_limit),
        "episode": _episode(core, data["episode"], shape, ep_arrays),
        "over": over.copy(),
        "level_seeds": level_seeds,
        "streams": [
            _stream(st, saved, shape, i)
            for i, (st, saved) in enumerate(zip(core.streams, streams, strict=True))
        ],  # fmt: skip
    }
    if channels:
        out["baselines"] = _baselines(core.baselines, data["baselines"], shape, n)
        out["shaping"] = core._checked_shaping(data["shaping"])
    return out


def _stream(stream, saved: Any, shape, i: int) -> tuple:
    try:
        return stream.checked_state(saved, shape)
    except ValueError as err:
        raise ValueError(f"env state: streams[{i}]: {err}") from err


def _episode(core, saved: Any, shape, ep_arrays) -> dict[str, np.ndarray]:
    new = serial.checked_arrays(core.ep, saved, ep_arrays, "episode")
    serial.check_range(new["length"], "episode.length", 0, core.time_limit)
    if "t" in new:
        serial.check_range(new["t"], "episode.t", 0, core.time_limit)
    for name in ("raw", "ret"):
        if not np.isfinite(new[name]).all():
            raise ValueError(f"env state: episode.{name} has values that are not finite")
    serial.check_range(new["side_effect"], "episode.side_effect", NOT_YET, np.finfo(float).max)
    if "hist" in new:
        serial.check_locations(new["hist"], shape, "episode.hist")
    return new


def _baselines(baselines: dict, saved: Any, shape, n: int) -> dict[str, tuple]:
    if not isinstance(saved, dict) or set(saved) != set(baselines):
        raise ValueError(f"env state: baselines must be a mapping of {sorted(baselines)}")
    out = {}
    for kind, base in baselines.items():
        what = f"baseline {kind}"
        arrays = serial.checked_arrays(base, saved[kind], ("board", "agent_locs"), what)
        serial.check_cells(arrays["board"], f"{what}.board")
        serial.check_locations(arrays["agent_locs"], shape, f"{what}.agent_locs")
        rngs = saved[kind].get("rngs")
        if not isinstance(rngs, list) or len(rngs) != n:
            raise ValueError(f"env state: {what}.rngs must list {n} generator states")
        gens = [
            serial.generator_from(g, f"env state: {what}.rngs[{i}]") for i, g in enumerate(rngs)
        ]
        if base.kind == "inaction" and any(g is None for g in gens):
            raise ValueError(f"env state: {what}.rngs: every inaction baseline needs a generator")
        out[kind] = (arrays, gens)
    return out


def apply_state(core, new: dict[str, Any]) -> None:
    """Set :func:`checked_state` output on ``core``."""
    serial.apply_game_state(core.state, new["game"])
    for name, value in new["episode"].items():
        setattr(core.ep, name, value)
    core.over, core.level_seeds = new["over"], new["level_seeds"]
    for stream, parsed in zip(core.streams, new["streams"], strict=True):
        stream.apply_state(parsed)
    for kind, (arrays, gens) in new.get("baselines", {}).items():
        base = core.baselines[kind]
        base.board, base.agent_locs = arrays["board"], arrays["agent_locs"]
        base.rngs = gens
    if "shaping" in new:
        core._apply_shaping(new["shaping"])
