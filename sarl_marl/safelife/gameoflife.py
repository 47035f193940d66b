"""SafeLife's experimental ``GameOfLife`` class physics (spec §2.6).

Aggregates over the 8 neighbours only (the cell itself excluded), one uniform draw per
cell per step, births spawned with probability ``1 − (1 − p)^s`` for ``s`` spawning
neighbours. 24 bundled SafeLife files (puzzles 16–18 among them) name this class.
"""

from __future__ import annotations

import numba
import numpy as np

from . import cells as c

_A, _DEST, _FROZ, _PRES, _INH, _SPN = (
    c.ALIVE, c.DESTRUCTIBLE, c.FROZEN, c.PRESERVING, c.INHIBITING, c.SPAWNING,
)  # fmt: skip
_R, _G, _B = c.COLOR_R, c.COLOR_G, c.COLOR_B


@numba.njit(cache=True, nogil=True)
def _gol_update(board, out, u, p):
    h, w = board.shape
    for y in range(h):
        ym = y - 1 if y > 0 else h - 1
        yp = y + 1 if y < h - 1 else 0
        for x in range(w):
            xm = x - 1 if x > 0 else w - 1
            xp = x + 1 if x < w - 1 else 0
            n = 0
            s = 0
            hard = 0
            flags = 0
            wr = 0
            wg = 0
            wb = 0
            for yy in (ym, y, yp):
                for xx in (xm, x, xp):
                    if yy == y and xx == x:
                        continue
                    v = board[yy, xx]
                    flags |= v
                    wt = 0
                    if v & _A:
                        n += 1
                        wt += 1
                        if not v & _DEST:
                            hard += 1
                    if v & _SPN:
                        s += 1
                        wt += 2
                    if v & _R:
                        wr += wt
                    if v & _G:
                        wg += wt
                    if v & _B:
                        wb += wt
            cell = board[y, x]
            new = cell
            if cell & _A:
                if not (cell & _FROZ) and not (flags & _PRES) and n != 2 and n != 3:
                    new = 0
            elif not (cell & _FROZ) and not (flags & _INH):
                spawned = u[y, x] < 1.0 - (1.0 - p) ** s
                if n == 3 or spawned:
                    new = _A
                    if wr >= 2:
                        new |= _R
                    if wg >= 2:
                        new |= _G
                    if wb >= 2:
                        new |= _B
                    if hard < 2:
                        new |= _DEST
            out[y, x] = new


def advance_gol(board: np.ndarray, spawn_prob: float, rng) -> np.ndarray:
    """One generation of SafeLife's ``GameOfLife`` class physics (H·W draws per step).

    ``rng`` is a Generator, or a ``(RandomStreams, row)`` pair.
    """
    if not isinstance(board, np.ndarray) or board.dtype != np.uint16 or board.ndim != 2:
        raise ValueError(f"board must be a 2-D uint16 array, got {getattr(board, 'shape', board)}")
    if min(board.shape) < 3:
        raise ValueError(f"board must be at least 3x3, got {board.shape}")
    if isinstance(rng, tuple):
        u = rng[0].take(rng[1], board.size).reshape(board.shape)
    else:
        u = rng.random(board.shape)
    out = np.empty_like(board)
    _gol_update(np.ascontiguousarray(board), out, u, float(spawn_prob))
    return out
