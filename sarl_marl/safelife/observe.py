"""Egocentric observations (spec §5): recentred views with exits pushed to the edge.

``observe(state)`` returns ``(B, A, h, w, C)`` uint8 bit planes (or raw ``uint32``
words with ``channels=None``). It reads the state and never changes it. Its kernels
index the board with the state's exit locations unchecked: states come only from
validated paths (see ``engine.GameState``). Views are 1..:data:`MAX_VIEW` cells a side.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numba
import numpy as np

from . import cells as c
from ._intrinsics import store_u64

#: SafeLife env default: bits 0..15 then the goal colours 25..27 (19 channels), §5.3.
DEFAULT_CHANNELS: tuple[int, ...] = tuple(range(16)) + (25, 26, 27)
#: SafeLife's training setup (``training/env_factory.py``): 15 channels, §5.3.
TRAINING_CHANNELS: tuple[int, ...] = (0, 1, 2, 3, 4, 7, 8, 9, 10, 11, 25, 26, 27, 12, 13)
DEFAULT_VIEW = (25, 25)
#: the largest view side (rows or columns)
MAX_VIEW = 255


@numba.njit(cache=True, nogil=True, _nrt=False)
def _view_index(y0, x0, vh, vw, bh, bw, ys, xs):
    for i in range(vh):
        ys[i] = (y0 - vh // 2 + i) % bh
    for j in range(vw):
        xs[j] = (x0 - vw // 2 + j) % bw


@numba.njit(cache=True, nogil=True, _nrt=False)
def _exit_pixel(ey, ex, y0, x0, vh, vw, bh, bw):
    dy = (ey - y0 + bh // 2) % bh - bh // 2
    dx = (ex - x0 + bw // 2) % bw - bw // 2
    return min(max(dy + vh // 2, 0), vh - 1), min(max(dx + vw // 2, 0), vw - 1)


def view_rows_cols(center, view_shape, board_shape) -> tuple[np.ndarray, np.ndarray]:
    """Board rows and columns of the egocentric view centred on ``center`` (§5.2).

    The one implementation of SafeLife's ``recenter_view`` indexing, shared by the
    observation kernels and :func:`.render.recenter`.
    """
    (vh, vw), (bh, bw) = view_shape, board_shape
    ys, xs = np.empty(vh, np.int64), np.empty(vw, np.int64)
    _view_index(int(center[0]), int(center[1]), vh, vw, bh, bw, ys, xs)
    return ys, xs


def exit_view_pixel(exit_loc, center, view_shape, board_shape) -> tuple[int, int]:
    """The view pixel that shows exit ``exit_loc``: its offset, clamped onto the view."""
    (vh, vw), (bh, bw) = view_shape, board_shape
    return _exit_pixel(int(exit_loc[0]), int(exit_loc[1]), int(center[0]), int(center[1]),
                       vh, vw, bh, bw)  # fmt: skip


@numba.njit(cache=True, nogil=True, _nrt=False)
def _words(board, goals, locs, exit_locs, n_exits, goal_word, out, ys, xs):
    """``out[b, a, i, j]`` = merged uint32 word seen by agent a at view pixel (i, j)."""
    nb, bh, bw = board.shape
    na, vh, vw = out.shape[1:4]
    for b in range(nb):
        for a in range(na):
            y0, x0 = (locs[b, a, 0], locs[b, a, 1]) if locs.shape[1] > 0 else (0, 0)
            _view_index(y0, x0, vh, vw, bh, bw, ys, xs)
            for i in range(vh):
                for j in range(vw):
                    by, bx = ys[i], xs[j]
                    g = goal_word[(goals[b, by, bx] >> 9) & 7]
                    out[b, a, i, j] = np.uint32(board[b, by, bx]) | g
            for e in range(n_exits[b]):
                ey, ex = exit_locs[b, e, 0], exit_locs[b, e, 1]
                vy, vx = _exit_pixel(ey, ex, y0, x0, vh, vw, bh, bw)
                g = goal_word[(goals[b, ey, ex] >> 9) & 7]
                out[b, a, vy, vx] = np.uint32(board[b, ey, ex]) | g


@numba.njit(cache=True, nogil=True, _nrt=False)
def _planes(board, goals, locs, exit_locs, n_exits, lut_board, lut_goal, out, ys, xs):
    """Bit planes: ``out[b, a, i, j, k] = lut_board[cell, k] | lut_goal[goal colour, k]``."""
    nb, bh, bw = board.shape
    na, vh, vw, nc = out.shape[1:5]
    for b in range(nb):
        for a in range(na):
            y0, x0 = (locs[b, a, 0], locs[b, a, 1]) if locs.shape[1] > 0 else (0, 0)
            _view_index(y0, x0, vh, vw, bh, bw, ys, xs)
            for i in range(vh):
                brow = board[b, ys[i]]
                grow = goals[b, ys[i]]
                for j in range(vw):
                    lb = lut_board[brow[xs[j]]]
                    lg = lut_goal[(grow[xs[j]] >> 9) & 7]
                    px = out[b, a, i, j]
                    for k in range(nc):
                        px[k] = lb[k] | lg[k]
            for e in range(n_exits[b]):
                ey, ex = exit_locs[b, e, 0], exit_locs[b, e, 1]
                vy, vx = _exit_pixel(ey, ex, y0, x0, vh, vw, bh, bw)
                lb = lut_board[board[b, ey, ex]]
                lg = lut_goal[(goals[b, ey, ex] >> 9) & 7]
                for k in range(nc):
                    out[b, a, vy, vx, k] = lb[k] | lg[k]


@numba.njit(cache=True, nogil=True, inline="always")
def _put(flat, off, w0, w1, last_at, sr, sl):
    """The last 9..16 bytes of a pixel at ``flat[off:]``, given as words ``w0``, ``w1``."""
    store_u64(flat, off, w0)
    store_u64(flat, off + last_at, ((w0 >> sr) | (w1 << sl)) if sr else w1)


@numba.njit(cache=True, nogil=True, _nrt=False)
def _planes_wide(board, goals, locs, exit_locs, n_exits, lut_board, lut_goal, out, ys, xs):
    """:func:`_planes` for 9..24 channels, tables as uint64 words (8 channels each).

    A pixel is two or three 8-byte stores, the last ending exactly at its last byte
    (overlapping the one before when ``nc % 8 != 0``), so no store reaches another pixel.
    """
    nb, bh, bw = board.shape
    na, vh, vw, nc = out.shape[1:5]
    three = lut_board.shape[1] == 3  # 17..24 channels: one more whole word first
    sr = np.uint64(8 * (nc % 8))
    sl = np.uint64(64 - 8 * (nc % 8))
    lead = 8 if three else 0
    last_at = nc - 8 - lead
    flat = out.reshape(-1)
    for b in range(nb):
        for a in range(na):
            y0, x0 = (locs[b, a, 0], locs[b, a, 1]) if locs.shape[1] > 0 else (0, 0)
            _view_index(y0, x0, vh, vw, bh, bw, ys, xs)
            start = off = (b * na + a) * vh * vw * nc
            for i in range(vh):
                brow = board[b, ys[i]]
                grow = goals[b, ys[i]]
                for j in range(vw):
                    v = brow[xs[j]]
                    g = (grow[xs[j]] >> 9) & 7
                    w0 = lut_board[v, 0] | lut_goal[g, 0]
                    w1 = lut_board[v, 1] | lut_goal[g, 1]
                    if three:
                        store_u64(flat, off, w0)
                        w0, w1 = w1, lut_board[v, 2] | lut_goal[g, 2]
                    _put(flat, off + lead, w0, w1, last_at, sr, sl)
                    off += nc
            for e in range(n_exits[b]):
                ey, ex = exit_locs[b, e, 0], exit_locs[b, e, 1]
                vy, vx = _exit_pixel(ey, ex, y0, x0, vh, vw, bh, bw)
                v = board[b, ey, ex]
                g = (goals[b, ey, ex] >> 9) & 7
                w0 = lut_board[v, 0] | lut_goal[g, 0]
                w1 = lut_board[v, 1] | lut_goal[g, 1]
                at = start + (vy * vw + vx) * nc
                if three:
                    store_u64(flat, at, w0)
                    w0, w1 = w1, lut_board[v, 2] | lut_goal[g, 2]
                _put(flat, at + lead, w0, w1, last_at, sr, sl)


def _goal_words(remove_white_goals: bool) -> np.ndarray:
    """Word bits contributed by each goal colour index (colour bits moved to 25..27)."""
    words = (np.arange(8, dtype=np.uint32) << (c.COLOR_SHIFT + 16)).astype(np.uint32)
    if remove_white_goals:
        words[7] = 0
    return words


@lru_cache(maxsize=16)
def _plane_tables(channels: tuple[int, ...], remove_white_goals: bool, wide: bool):
    """Plane bytes of every cell value and goal colour; ``wide``: as uint64 words."""
    ch = np.asarray(channels, dtype=np.uint32)
    cellv = np.arange(1 << 16, dtype=np.uint32)[:, None]
    goal = _goal_words(remove_white_goals)[:, None]
    tables = [((cellv >> ch) & 1).astype(np.uint8), ((goal >> ch) & 1).astype(np.uint8)]
    if wide:  # pad each row to whole words (zeros), read as uint64
        nbytes = -(-len(ch) // 8) * 8
        tables = [np.pad(t, ((0, 0), (0, nbytes - t.shape[1]))).view(np.uint64) for t in tables]
    return tuple(tables)


def _ints(values, low: int, high: int) -> bool:
    """``values`` is a sequence (not a string) of ints (not bools) in ``[low, high]``."""
    if isinstance(values, str | bytes) or not isinstance(values, Sequence | np.ndarray):
        return False
    return all(isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)
               and low <= v <= high for v in values)  # fmt: skip


def check_view(view_shape: Sequence[int], channels: Sequence[int] | None) -> None:
    """Two integer view sides in 1..:data:`MAX_VIEW`; channels: bit indices 0..31."""
    if not _ints(view_shape, 1, MAX_VIEW) or len(view_shape) != 2:
        raise ValueError(f"view_shape must be two integers in 1..{MAX_VIEW}, got {view_shape!r}")
    if channels is not None and (not _ints(channels, 0, 31) or len(channels) == 0):
        raise ValueError(f"channels must be bit indices in 0..31, got {channels!r}")


def observe(
    state,
    view_shape: Sequence[int] = DEFAULT_VIEW,
    channels: Sequence[int] | None = TRAINING_CHANNELS,
    remove_white_goals: bool = True,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Observations of every agent: ``(B, A, h, w, C)`` uint8, or ``(B, A, h, w)`` uint32.

    With no agents on a board the view is centred on (0, 0) and has one agent slot.
    """
    check_view(view_shape, channels)
    vh, vw = int(view_shape[0]), int(view_shape[1])
    nb = state.board.shape[0]
    na = max(state.agent_locs.shape[1], 1)
    args = (state.board, state.goals, state.agent_locs, state.exit_locs, state.n_exits)
    index = (np.empty(vh, np.int64), np.empty(vw, np.int64))  # scratch: view rows, columns
    if channels is None:
        words = np.empty((nb, na, vh, vw), np.uint32)
        _words(*args, _goal_words(remove_white_goals), words, *index)
        return words
    shape = (nb, na, vh, vw, len(channels))
    if out is None:
        out = np.empty(shape, np.uint8)
    elif out.shape != shape or out.dtype != np.uint8:
        raise ValueError(f"out must be a uint8 array of shape {shape}, got {out.dtype} {out.shape}")
    wide = 9 <= len(channels) <= 24 and out.flags.c_contiguous
    tables = _plane_tables(tuple(int(x) for x in channels), remove_white_goals, wide)
    (_planes_wide if wide else _planes)(*args, *tables, out, *index)
    return out
