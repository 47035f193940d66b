"""Egocentric observations (spec §5): recentred views with exits pushed to the edge.

``observe(state)`` returns ``(B, A, h, w, C)`` uint8 bit planes (or raw ``uint32``
words with ``channels=None``). It reads the state and never changes it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from . import cells as c

#: SafeLife env default: bits 0..15 then the goal colours 25..27 (19 channels), §5.3.
DEFAULT_CHANNELS: tuple[int, ...] = tuple(range(16)) + (25, 26, 27)
#: SafeLife's training setup (``training/env_factory.py``): 15 channels, §5.3.
TRAINING_CHANNELS: tuple[int, ...] = (0, 1, 2, 3, 4, 7, 8, 9, 10, 11, 25, 26, 27, 12, 13)
DEFAULT_VIEW = (25, 25)
_WHITE = c.COLOR_MASK


@numba.njit(cache=True, nogil=True)
def _words(board, goals, locs, exit_locs, n_exits, vh, vw, remove_white, out):
    """``out[b, a, i, j]`` = merged uint32 word seen by agent a at view pixel (i, j)."""
    nb, bh, bw = board.shape
    na = out.shape[1]
    for b in range(nb):
        for a in range(na):
            if locs.shape[1] > 0:
                y0, x0 = locs[b, a, 0], locs[b, a, 1]
            else:
                y0, x0 = 0, 0
            for i in range(vh):
                by = (y0 - vh // 2 + i) % bh
                for j in range(vw):
                    bx = (x0 - vw // 2 + j) % bw
                    g = goals[b, by, bx] & _WHITE
                    if remove_white and g == _WHITE:
                        g = 0
                    out[b, a, i, j] = np.uint32(board[b, by, bx]) | (np.uint32(g) << 16)
            for e in range(n_exits[b]):
                ey, ex = exit_locs[b, e, 0], exit_locs[b, e, 1]
                dy = (ey - y0 + bh // 2) % bh - bh // 2
                dx = (ex - x0 + bw // 2) % bw - bw // 2
                vy = min(max(dy + vh // 2, 0), vh - 1)
                vx = min(max(dx + vw // 2, 0), vw - 1)
                g = goals[b, ey, ex] & _WHITE
                if remove_white and g == _WHITE:
                    g = 0
                out[b, a, vy, vx] = np.uint32(board[b, ey, ex]) | (np.uint32(g) << 16)


@numba.njit(cache=True, nogil=True)
def _planes(words, channels, out):
    nb, na, vh, vw = words.shape
    for b in range(nb):
        for a in range(na):
            for i in range(vh):
                for j in range(vw):
                    w = words[b, a, i, j]
                    for k in range(channels.shape[0]):
                        out[b, a, i, j, k] = (w >> channels[k]) & 1


def check_view(view_shape: Sequence[int], channels: Sequence[int] | None) -> None:
    if len(view_shape) != 2 or min(view_shape) < 1:
        raise ValueError(f"view_shape must be two positive ints, got {tuple(view_shape)}")
    if channels is not None:
        if len(channels) == 0 or any(not 0 <= int(ch) < 32 for ch in channels):
            raise ValueError(f"channels must be bit indices in 0..31, got {tuple(channels)}")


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
    words = np.empty((nb, na, vh, vw), np.uint32)
    _words(
        state.board, state.goals, state.agent_locs, state.exit_locs, state.n_exits,
        vh, vw, remove_white_goals, words,
    )  # fmt: skip
    if channels is None:
        return words
    ch = np.asarray(channels, dtype=np.uint32)
    if out is None:
        out = np.empty((nb, na, vh, vw, len(ch)), np.uint8)
    _planes(words, ch, out)
    return out
