"""Generate one level from a config: partition, agents and exit, regions, buffer, goals.

:func:`generate_level` follows spec §1.1: resolve the top-level values, partition the
board, place agents and the exit in buffer cells (their 3×3 blocks stay empty),
populate every region (the first with ``starting_region`` when set, the others with
a fresh draw of ``later_regions``), populate the buffer with ``buffer_region``, paint
white goals over the buffer, and build a :class:`~sarl_marl.safelife.level.Level`
(new-format ``agent_locs``, orientation right, one points table per agent).
Every random draw comes from the one ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import logging

import numpy as np

from .. import cells as c
from ..level import DEFAULT_POINTS_TABLE, GAME_CLASS, Level
from .config import PARTITION_KEYS, ProcgenConfig, check_board_shape, load_config, resolve
from .fences import dilate
from .layers import GenStats, populate_region
from .partition import partition

log = logging.getLogger(__name__)

#: orientation 1 (right) in bits 12–13, set on every generated agent
ORIENTATION_RIGHT = 1 << c.ORIENTATION_SHIFT
_AGENT_FLAGS = ("alive", "pushable", "pullable", "destructible", "frozen", "preserving",
                "inhibiting", "spawning")  # fmt: skip
#: partitions tried before a board with no buffer cell is reported as too small
_PARTITION_TRIES = 20


def _agent_types(params: dict) -> dict[str, tuple[int, np.ndarray]]:
    """name -> (cell value without orientation, points table (8, 9))."""
    types = {"default": (c.PROCGEN_AGENT, DEFAULT_POINTS_TABLE.copy())}
    for name, adef in (params.get("agent_types") or {}).items():
        adef = adef or {}
        where = f"agent_types[{name!r}]"
        color = adef.get("color") or "black"
        if color not in c.COLOR_NAMES:
            raise ValueError(f"{where}.color: unknown colour {color!r}")
        value = c.AGENT | c.FROZEN | c.with_color(0, color)
        for flag in adef.get("flags", ["preserving", "inhibiting"]):
            if flag not in _AGENT_FLAGS:
                raise ValueError(f"{where}.flags: unknown flag {flag!r}; known: {_AGENT_FLAGS}")
            value |= c.FLAG_NAMES[flag]
        table = adef.get("points_table")
        table = DEFAULT_POINTS_TABLE.copy() if table is None else np.asarray(table, np.int64)
        if table.shape != (8, 9):
            raise ValueError(f"{where}.points_table must be 8 rows of 9 numbers, got {table.shape}")
        types[name] = (value, table)
    return types


def _partition_params(params: dict, rng) -> tuple[int, int, float]:
    part = resolve(params.get("partitioning") or {}, rng, "partitioning")
    unknown = set(part) - PARTITION_KEYS
    if unknown:
        raise ValueError(f"unknown partitioning key(s) {sorted(unknown)}")
    try:
        lo, hi = int(part.get("min_regions", 2)), int(part.get("max_regions", 5))
        alpha = float(part.get("alpha", 1.0))
    except (TypeError, ValueError) as err:
        raise ValueError(f"partitioning: bad value ({err})") from err
    if lo < 1 or hi < lo:
        raise ValueError(f"partitioning: impossible range min_regions={lo}, max_regions={hi}")
    if alpha <= 0:
        raise ValueError(f"partitioning.alpha must be > 0, got {alpha}")
    return lo, hi, alpha


def _place_agents(regions: np.ndarray, n_agents: int, rng) -> tuple[np.ndarray, tuple[int, int]]:
    """Agent cells drawn without replacement from the buffer; the exit farthest from them."""
    h, w = regions.shape
    buffer = np.flatnonzero(regions.reshape(-1) == 0)
    n = min(n_agents, len(buffer))
    locs = np.array(np.unravel_index(rng.choice(buffer, size=n, replace=False), (h, w))).T
    yy, xx = np.divmod(buffer, w)
    dist = np.zeros(len(buffer), np.int64)
    for y, x in locs:
        dy, dx = np.abs(yy - y), np.abs(xx - x)
        dist += np.minimum(dy, h - dy) + np.minimum(dx, w - dx)
    taken = np.isin(buffer, locs[:, 0] * w + locs[:, 1])
    dist[taken] = -1
    exit_cell = divmod(int(buffer[int(np.argmax(dist))]), w)
    return locs.astype(np.int64).reshape(-1, 2), exit_cell


def _region_type(params: dict, key: str, rng) -> str | None:
    name = resolve(params.get(key), rng, key)
    return None if name is None else str(name)


def generate_level(
    config: ProcgenConfig | str | dict, rng: np.random.Generator, name: str | None = None
) -> tuple[Level, GenStats]:
    """One procedural level and its generation counters (pattern layers tried / failed)."""
    cfg = load_config(config)
    params = cfg.params
    stats = GenStats()
    shape = check_board_shape(resolve(params.get("board_shape", [26, 26]), rng, "board_shape"))
    min_perf = resolve(params.get("min_performance", -1), rng, "min_performance")
    try:
        min_perf = float(min_perf)
    except (TypeError, ValueError) as err:
        raise ValueError(f"min_performance must be a number, got {min_perf!r}") from err
    lo, hi, alpha = _partition_params(params, rng)
    types = _agent_types(params)
    agents = [resolve(a, rng, "agents") for a in resolve(params.get("agents") or [], rng, "agents")]
    agents = [str(a) for a in agents if a in types]
    if not agents:
        raise ValueError(f"agents: no known agent type in {params.get('agents')!r}")
    for _ in range(_PARTITION_TRIES):
        regions = partition(shape, rng, lo, hi, alpha)
        if (regions == 0).sum() >= len(agents) + 1:
            break
    else:
        raise ValueError(f"board_shape {list(shape)} is too small: no buffer cells for the agents")
    locs, exit_cell = _place_agents(regions, len(agents), rng)
    keep = np.zeros(shape, bool)
    keep[tuple(locs.T)] = True
    keep[exit_cell] = True
    regions[dilate(keep)] = -1
    board, goals = _populate(params, regions, rng, stats)
    goals[(regions <= 0) & (goals & c.COLOR_MASK == 0)] |= np.uint16(c.COLOR_MASK)
    board[exit_cell] = c.LEVEL_EXIT
    for (y, x), a in zip(locs, agents, strict=True):
        board[y, x] = types[a][0] | ORIENTATION_RIGHT
    level = Level(
        board=board, goals=goals, agent_locs=locs, agent_names=tuple(agents),
        spawn_prob=0.3, min_performance=min_perf,
        points_table=np.stack([types[a][1] for a in agents]), class_name=GAME_CLASS,
        name=name or cfg.name,
    )  # fmt: skip
    return level, stats


def _populate(params: dict, regions: np.ndarray, rng, stats: GenStats):
    named = params.get("named_regions") or {}
    board = np.zeros(regions.shape, np.uint16)
    goals = np.zeros(regions.shape, np.uint16)
    use_start = params.get("starting_region") is not None
    for k in range(1, int(regions.max()) + 1):
        inside = regions == k
        if not inside.any():
            continue
        key = "starting_region" if use_start else "later_regions"
        rtype = _region_type(params, key, rng)
        if rtype not in named:
            log.warning("unknown region type %r (%s); region left empty", rtype, key)
            stats.unknown_regions += 1
            stats.regions.append(f"?{rtype}")
            continue
        use_start = False
        stats.regions.append(rtype)
        b, g = populate_region(inside, named[rtype], rng, stats, f"named_regions[{rtype!r}]")
        board |= b
        goals |= g
    btype = _region_type(params, "buffer_region", rng)
    if btype is not None:
        if btype in named:
            stats.regions.append(f"buffer:{btype}")
            b, g = populate_region(
                regions == 0, named[btype], rng, stats, f"named_regions[{btype!r}]"
            )
            board |= b
            goals |= g
        else:
            log.warning("unknown buffer_region %r; buffer left empty", btype)
            stats.unknown_regions += 1
    return board, goals
