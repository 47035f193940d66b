"""The pattern search: grow still lifes and period-p oscillators (spec §1.8).

A stochastic local search at a fixed temperature over ``p`` stacked time layers of a
region board. Only four kinds of cell take part: empty, wall (frozen), life (alive) and
tree (frozen + alive); their kind code is ``alive | frozen << 1``. Layers ``1..p-1``
are the successive generations of layer 0 under a simplified rule (frozen cells never
change, life survives with 2 or 3 live neighbours, an empty cell with exactly 3 live
neighbours is born; trees count as live), kept up to date incrementally together with
the 3×3 live counts of every layer.

Every iteration picks a focus cell (a violating VIOL cell, else an unused seed, else
any NEW cell), proposes every NEW cell of the ``(2p+1)²`` square around it changed to
each of its three other kinds (no "stay" move), scores each proposal by
``E = ΔV − b·ΔO + penalty(new kind)`` and applies one with probability
``∝ exp(−E/T)``. :func:`.search.search` is the numba kernel; :func:`grow_pattern` adds the
Python-side acceptance test and retries and never raises for a failed search.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import numpy as np

from .. import cells as c
from ..streams import bitgen_handle
from .search import NEW, OSC, SUCCESS, VIOL, boltzmann_table, search, square_table

__all__ = ["NEW", "OSC", "VIOL", "PatternParams", "PatternResult", "board_kinds", "grow_pattern"]

log = logging.getLogger(__name__)

KIND_EMPTY, KIND_LIFE, KIND_WALL, KIND_TREE = 0, 1, 2, 3
_KIND_VALUE = np.array([c.EMPTY, c.LIFE, c.WALL, c.TREE], dtype=np.uint16)


@dataclass(frozen=True)
class PatternParams:
    """Resolved ``pattern`` block of a layer (spec §1.3; defaults there)."""

    period: int = 1
    min_fill: float = 0.2
    max_fill: float = 0.4
    temperature: float = 0.5
    osc_bonus: float = 0.3
    alive: tuple[float, float] = (0.0, 0.0)
    wall: tuple[float, float] = (100.0, 100.0)
    tree: tuple[float, float] = (100.0, 100.0)
    max_iter: float = 40.0
    num_retries: int = 10


def board_kinds(board: np.ndarray) -> np.ndarray:
    """Kind code (alive | frozen << 1) of every cell of a board."""
    alive = (board & c.ALIVE) != 0
    frozen = (board & c.FROZEN) != 0
    return (alive.astype(np.int8) | (frozen.astype(np.int8) << 1)).astype(np.int8)


@functools.lru_cache(maxsize=32)
def _squares(shape: tuple[int, int], period: int) -> tuple[np.ndarray, ...]:
    """Radius-1..p+1 square tables for a board shape (cached; never mutated)."""
    return tuple(
        square_table(shape[0], shape[1], r).astype(np.uint32) for r in range(1, period + 2)
    )


@functools.lru_cache(maxsize=64)
def _boltzmann(period: int, temperature: float, osc_bonus: float) -> np.ndarray:
    return boltzmann_table(period, temperature, osc_bonus)


@dataclass
class PatternResult:
    board: np.ndarray
    success: bool
    tries: int
    failure: str = ""


def grow_pattern(
    board: np.ndarray,
    mask: np.ndarray,
    seeds: np.ndarray | None,
    period: int,
    params: PatternParams,
    osc_bonus: float,
    rng: np.random.Generator,
) -> PatternResult:
    """Search for a pattern and apply SafeLife's acceptance test and retries (§1.8).

    Overfull patterns retry with ``max_fill × 1.07``, non-converged searches with
    ``min_fill × 0.94``; after ``num_retries`` retries the board comes back unchanged
    with ``success=False`` (logged at debug level, as SafeLife does).
    """
    if seeds is None:
        seeds = np.flatnonzero(mask.reshape(-1) != 0)
    seeds = np.asarray(seeds, dtype=np.int64)
    new = (mask & NEW) != 0
    area = int(new.sum())
    pen_lo = np.array([0.0, params.alive[0], params.wall[0], params.tree[0]])
    pen_hi = np.array([0.0, params.alive[1], params.wall[1], params.tree[1]])
    kinds0 = board_kinds(board)
    flat_mask = np.ascontiguousarray(mask, dtype=np.uint8).reshape(-1)
    squares = _squares(board.shape, max(int(period), 1))
    tab = _boltzmann(max(int(period), 1), float(params.temperature), float(osc_bonus))
    min_fill, max_fill = params.min_fill, params.max_fill
    retries = params.num_retries
    bitgen = bitgen_handle(rng)  # the search draws from rng through its C interface
    tries = 0
    while True:
        tries += 1
        kinds = kinds0.copy()
        status, _ = search(
            kinds.reshape(-1), flat_mask, seeds, int(period), float(params.max_iter),
            float(min_fill), float(params.temperature), float(osc_bonus), pen_lo, pen_hi,
            squares[0], squares, tab, bitgen,
        )  # fmt: skip
        if status == SUCCESS:
            fill = float((kinds[new] != KIND_EMPTY).sum()) / area if area else 0.0
            if fill <= max_fill:
                out = board.copy()
                changed = kinds != kinds0
                out[changed] = _KIND_VALUE[kinds[changed]]
                return PatternResult(out, True, tries)
            failure, max_fill = "overfull", max_fill * 1.07
        else:
            failure, min_fill = "max-iter", min_fill * 0.94
        if retries <= 0:
            log.debug("pattern search failed (%s) after %d tries; no pattern added", failure, tries)
            return PatternResult(board.copy(), False, tries, failure)
        retries -= 1
