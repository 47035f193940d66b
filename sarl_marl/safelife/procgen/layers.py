"""Region population: apply a region type's layers to one region (spec §1.6).

A region is populated on its own board (zeros outside it). Each cell carries three
generation-mask bits: NEW (may receive a new cell), OSC (may oscillate) and VIOL (its
rule violations count). Layers run in order: fences, spawners, tree lattice, pattern,
then the movable / hardened conversions of the layer's new cells, the buffer zone, the
board / goals bookkeeping and fountains. The result is the region's board and goals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import cells as c
from ..physics import advance_board
from .fences import block_sum, build_fence, dilate, tree_lattice
from .patterns import NEW, OSC, VIOL, PatternParams, grow_pattern
from .values import (
    MAX_BOARD,
    MAX_ITER,
    MAX_PERIOD,
    MAX_RETRIES,
    check_effort,
    integer,
    real,
    resolve,
    search_effort,
)

TARGETS = ("board", "goals", "both")


@dataclass
class GenStats:
    """Counters of one generation run (pattern layers tried / failed, regions drawn)."""

    pattern_layers: int = 0
    failed_layers: int = 0
    pattern_tries: int = 0
    regions: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Layer:
    """One resolved layer of a region type (keys and defaults of spec §1.3)."""

    color: int = 0  # colour bits
    fences: float = 0.0
    spawners: float = 0.0
    tree_lattice: tuple[int, bool] | None = None  # (spacing, stagger)
    pattern: PatternParams | None = None
    movable_walls: float = 0.0
    movable_trees: float = 0.0
    hardened_life: float = 0.0
    buffer_zone: int = 0
    target: str = "board"
    fountains: float = 0.0


def _prob(m: dict, key: str, where: str) -> float:
    return real(m.get(key, 0.0), f"{where}.{key}", 0.0, 1.0)


def _color_bits(name, where: str) -> int:
    if name is None:
        return 0
    if not isinstance(name, str) or (name not in c.COLOR_NAMES and name not in c.COLOR_SUFFIXES):
        raise ValueError(f"{where}: unknown colour {name!r}; expected one of {c.COLOR_NAMES}")
    return c.with_color(0, name)


def _pair(pat: dict, key: str, default, where: str) -> tuple[float, float]:
    v = pat.get(key, default)
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise ValueError(f"{where}.pattern.{key} must be a pair [low, high], got {v!r}")
    lo, hi = (real(x, f"{where}.pattern.{key}") for x in v)
    return lo, hi


def parse_pattern(pat: dict, where: str) -> PatternParams:
    """Validated :class:`PatternParams` from a resolved ``pattern`` mapping."""
    w = f"{where}.pattern"
    period = integer(pat.get("period", 1), f"{w}.period", 0, MAX_PERIOD)
    min_fill = real(pat.get("min_fill", 0.2), f"{w}.min_fill", 0.0, 1.0)
    max_fill = real(pat.get("max_fill", 2 * min_fill), f"{w}.max_fill", 0.0)
    if max_fill < min_fill:
        raise ValueError(f"{w}.max_fill {max_fill} < min_fill {min_fill}")
    return PatternParams(
        period=period, min_fill=min_fill, max_fill=max_fill,
        temperature=real(pat.get("temperature", 0.5), f"{w}.temperature", 0.0, above=True),
        osc_bonus=real(pat.get("osc_bonus", 0.3), f"{w}.osc_bonus"),
        alive=_pair(pat, "alive", (0, 0), where), wall=_pair(pat, "wall", (100, 100), where),
        tree=_pair(pat, "tree", (100, 100), where),
        max_iter=real(pat.get("max_iter", 40), f"{w}.max_iter", 0.0, MAX_ITER, above=True),
        num_retries=integer(pat.get("num_retries", 10), f"{w}.num_retries", 0, MAX_RETRIES),
    )  # fmt: skip


def _lattice(value, where: str) -> tuple[int, bool] | None:
    if value is True:
        return (5, True)
    if value is None or value is False:
        return None
    if not isinstance(value, dict):
        raise ValueError(f"{where}.tree_lattice must be true or a mapping, got {value!r}")
    stagger = value.get("stagger", True)
    if not isinstance(stagger, bool):
        raise ValueError(f"{where}.tree_lattice.stagger must be true or false, got {stagger!r}")
    return integer(value.get("spacing", 5), f"{where}.tree_lattice.spacing", 1, MAX_BOARD), stagger


def parse_layer(m: dict, where: str) -> Layer:
    """Validated :class:`Layer` from a resolved layer mapping."""
    if not isinstance(m, dict):
        raise ValueError(f"{where} must be a mapping, got {m!r}")
    target = m.get("target", "board")
    if target not in TARGETS:
        raise ValueError(f"{where}.target must be one of {TARGETS}, got {target!r}")
    bz = integer(m.get("buffer_zone", 0), f"{where}.buffer_zone", 0, MAX_BOARD)
    pat = m.get("pattern")
    if pat is not None and not isinstance(pat, dict):
        raise ValueError(f"{where}.pattern must be a mapping, got {pat!r}")
    return Layer(
        color=_color_bits(m.get("color"), where), fences=_prob(m, "fences", where),
        spawners=_prob(m, "spawners", where), tree_lattice=_lattice(m.get("tree_lattice"), where),
        pattern=None if pat is None else parse_pattern(pat, where),
        movable_walls=_prob(m, "movable_walls", where),
        movable_trees=_prob(m, "movable_trees", where),
        hardened_life=_prob(m, "hardened_life", where), buffer_zone=bz, target=target,
        fountains=_prob(m, "fountains", where),
    )  # fmt: skip


@dataclass
class _Region:
    board: np.ndarray
    mask: np.ndarray
    inside: np.ndarray
    fg: np.ndarray
    bg: np.ndarray
    bg_color: np.ndarray
    seeds: np.ndarray | None = None
    max_period: int = 1


def populate_region(
    inside: np.ndarray, layers: list, rng: np.random.Generator, stats: GenStats, where: str
) -> tuple[np.ndarray, np.ndarray]:
    """Board and goals (H, W) uint16 of one region (``inside``: boolean region cells)."""
    shape = inside.shape
    mask = np.zeros(shape, np.uint8)
    mask[dilate(inside) & ~inside] = VIOL
    mask[inside] = NEW | OSC | VIOL
    z = np.zeros(shape, bool)
    reg = _Region(np.zeros(shape, np.uint16), mask, inside, z, z.copy(), z.copy())
    for i, raw in enumerate(layers):
        lwhere = f"{where}[{i}]"
        _apply_layer(reg, parse_layer(resolve(raw, rng, lwhere), lwhere), rng, stats, lwhere)
    goals = np.where(reg.bg, reg.board, 0).astype(np.uint16)
    goals &= np.uint16(~c.SPAWNING & 0xFFFF)
    goals[~reg.bg_color] &= np.uint16(~c.COLOR_MASK & 0xFFFF)
    return np.where(reg.fg, reg.board, 0).astype(np.uint16), goals


def _coin(rng: np.random.Generator, shape, p: float) -> np.ndarray:
    return rng.random(shape) < p


def _apply_layer(reg: _Region, layer: Layer, rng, stats: GenStats, where: str) -> None:
    board, mask = reg.board, reg.mask
    board0 = board.copy()
    new0 = (mask & NEW) != 0
    interior = new0 & (block_sum((~new0).astype(np.int64)) == 0)
    if layer.fences > 0:
        fence = build_fence(new0, rng) & _coin(rng, board.shape, layer.fences)
        mask[fence] &= np.uint8(~(NEW | OSC) & 0xFF)
        board[fence] = c.WALL
    if layer.spawners > 0:
        spawn = interior & _coin(rng, board.shape, layer.spawners)
        if not spawn.any() and interior.any():
            cand = np.flatnonzero(interior)
            spawn.reshape(-1)[cand[int(rng.random() * len(cand))]] = True
        mask[spawn] &= np.uint8(~NEW & 0xFF)
        board[spawn] = c.SPAWNER | layer.color
    if layer.tree_lattice is not None:
        spacing, stagger = layer.tree_lattice
        trees = tree_lattice(board.shape, spacing, stagger) & ((mask & NEW) != 0)
        board[trees] = c.TREE | layer.color
    period = None
    if layer.pattern is not None:
        period = layer.pattern.period
        _pattern_step(reg, layer, board0, rng, stats, where)
        board = reg.board
    new = board != board0
    _convert(board, new, c.WALL, layer.movable_walls, rng, set_bits=c.MOVABLE)
    _convert(board, new, c.TREE, layer.movable_trees, rng, set_bits=c.MOVABLE)
    _convert(board, new, c.LIFE, layer.hardened_life, rng, clear_bits=c.DESTRUCTIBLE)
    live = (board & c.ALIVE) != 0
    mask[dilate(live, layer.buffer_zone)] &= np.uint8(~NEW & 0xFF)
    _bookkeeping(reg, layer, new, live, period)
    if layer.fountains > 0:
        _fountains(reg, layer, rng)


def _pattern_step(reg: _Region, layer: Layer, board0, rng, stats: GenStats, where: str) -> None:
    pat = layer.pattern
    # the board's cells bound the region's (load_config checks the whole level's)
    check_effort(search_effort(reg.board.size, pat.period, pat.max_iter, pat.num_retries),
                 f"{where}.pattern")  # fmt: skip
    mask = reg.mask
    if pat.period == 1:
        gmask, period, bonus = mask & np.uint8(~OSC & 0xFF), reg.max_period, 0.0
    elif pat.period == 0:
        gmask, period, bonus = mask & np.uint8(~VIOL & 0xFF), reg.max_period, 0.0
    elif pat.period >= reg.max_period:
        reg.max_period = pat.period
        gmask, period, bonus = mask.copy(), pat.period, pat.osc_bonus
    else:
        raise ValueError(
            f"{where}.pattern.period {pat.period} is below the region's period {reg.max_period}"
        )
    result = grow_pattern(reg.board, gmask, reg.seeds, period, pat, bonus, rng)
    stats.pattern_layers += 1
    stats.pattern_tries += result.tries
    stats.failed_layers += not result.success
    board = result.board
    phases = [board]
    for _ in range(reg.max_period - 1):
        phases.append(advance_board(phases[-1], 0.3, rng))
    nonempty = np.stack(phases) != 0
    still = nonempty.all(axis=0)
    osc = nonempty.any(axis=0) & ~still
    mask[osc] &= np.uint8(~(NEW | VIOL) & 0xFF)
    mask[still | dilate(osc)] &= np.uint8(~(NEW | OSC) & 0xFF)
    recolor = ((board & c.ALIVE) != 0) & (board != board0)
    board[recolor] += np.uint16(layer.color)
    reg.board = board
    reg.seeds = np.flatnonzero((((board & c.ALIVE) != 0) & reg.inside).reshape(-1))


def _convert(board, new, kind: int, p: float, rng, set_bits: int = 0, clear_bits: int = 0):
    """Each new cell of exactly ``kind`` (ignoring colour) is converted with probability p."""
    if p <= 0:
        return
    hit = new & ((board & np.uint16(~c.COLOR_MASK & 0xFFFF)) == kind) & _coin(rng, board.shape, p)
    board[hit] = (board[hit] | np.uint16(set_bits)) & np.uint16(~clear_bits & 0xFFFF)


def _bookkeeping(reg: _Region, layer: Layer, new, live, period) -> None:
    """Which of the layer's new cells reach the board (fg) and the goals (bg), §1.6 step 7."""
    periodic = period is None or period > 0
    if layer.target == "board":
        reg.fg |= new
        if periodic:
            reg.bg |= new
    elif layer.target == "goals":
        reg.bg |= new
        reg.bg_color |= new
        reg.fg |= new & ~live
    else:  # both
        reg.fg |= new
        if periodic:
            reg.bg |= new
            reg.bg_color |= new


def _fountains(reg: _Region, layer: Layer, rng) -> None:
    newm = (reg.mask & NEW) != 0
    fountain = newm & _coin(rng, newm.shape, layer.fountains)
    surround = dilate(fountain) & newm
    reg.mask[surround] = VIOL
    if layer.buffer_zone > 0:
        reg.mask[dilate(surround, layer.buffer_zone)] &= np.uint8(~NEW & 0xFF)
    reg.board[surround] = c.WALL | layer.color
    reg.board[fountain] = c.FOUNTAIN | layer.color
    reg.fg |= fountain
    reg.bg |= surround
    reg.bg_color |= surround
