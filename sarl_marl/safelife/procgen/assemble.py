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

import numpy as np

from .. import cells as c
from ..level import GAME_CLASS, Level
from .config import (
    ProcgenConfig,
    agent_names,
    agent_types,
    load_config,
    partition_params,
    region_name,
)
from .fences import dilate
from .layers import GenStats, populate_region
from .partition import partition
from .values import check_board_shape, real, resolve

#: orientation 1 (right) in bits 12–13, set on every generated agent
ORIENTATION_RIGHT = 1 << c.ORIENTATION_SHIFT
#: partitions tried before a board with no buffer cell is reported as too small
_PARTITION_TRIES = 20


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


def _region_type(params: dict, key: str, rng, optional: bool) -> str | None:
    named = params.get("named_regions") or {}
    return region_name(resolve(params.get(key), rng, key), key, named, optional)


def generate_level(
    config: ProcgenConfig | str | dict, rng: np.random.Generator, name: str | None = None
) -> tuple[Level, GenStats]:
    """One procedural level and its generation counters (pattern layers tried / failed)."""
    cfg = load_config(config)
    params = cfg.params
    stats = GenStats()
    shape = check_board_shape(resolve(params.get("board_shape", [26, 26]), rng, "board_shape"))
    min_perf = resolve(params.get("min_performance", -1), rng, "min_performance")
    min_perf = real(min_perf, "min_performance", -1.0, 1.0)
    lo, hi, alpha = partition_params(resolve(params.get("partitioning") or {}, rng, "partitioning"))
    types = agent_types(params)
    drawn = resolve(params.get("agents") or [], rng, "agents")
    agents = [resolve(a, rng, "agents") for a in agent_names(drawn, types)]
    agent_names(agents, types)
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
        rtype = _region_type(params, key, rng, optional=False)
        use_start = False
        stats.regions.append(rtype)
        b, g = populate_region(inside, named[rtype], rng, stats, f"named_regions[{rtype!r}]")
        board |= b
        goals |= g
    btype = _region_type(params, "buffer_region", rng, optional=True)
    if btype is not None:
        stats.regions.append(f"buffer:{btype}")
        b, g = populate_region(regions == 0, named[btype], rng, stats, f"named_regions[{btype!r}]")
        board |= b
        goals |= g
    return board, goals
