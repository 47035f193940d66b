"""Board physics: SafeLife's cellular automaton, batched over B boards (spec §2).

``advance(boards, spawn_prob, rngs)`` updates B boards of shape ``(B, H, W)`` by one
generation, exactly as SafeLife 1.2.2's C ``advance_board``: aggregates over the 3×3
block *including* the cell itself, preserving / inhibiting / spawning / frozen flags,
per-bit colour majority and the destructibility vote.

Randomness (§2.2): each board owns one ``numpy.random.Generator``. Exactly one uniform
double is consumed per cell that reaches the spawn test (dead, not frozen, not
inhibited, not a B3 birth, a spawner in its block), in row-major order, compared as
``u < float32(spawn_prob)``. Because eligibility depends only on the pre-update board,
the kernel first collects the eligible cells, then each board draws ``k`` doubles in
one call and the spawns are written back.

The experimental ``GameOfLife`` physics (§2.6, 8-neighbour rule with one draw per
cell) is available as ``advance_gol`` for levels that name that class.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from . import cells as c

_A, _DEST, _FROZ, _PRES, _INH, _SPN, _EXIT = (
    c.ALIVE,
    c.DESTRUCTIBLE,
    c.FROZEN,
    c.PRESERVING,
    c.INHIBITING,
    c.SPAWNING,
    c.EXIT,
)
_R, _G, _B = c.COLOR_R, c.COLOR_G, c.COLOR_B


@numba.njit(cache=True, nogil=True)
def _block_update(board, out, cand_idx, cand_val):
    """One SafeLifeGame generation of one ``(H, W)`` board into ``out``.

    Spawn candidates are left unchanged in ``out``; their flat indices (row-major)
    and would-be values go to ``cand_idx`` / ``cand_val``. Returns their count.
    """
    h, w = board.shape
    k = 0
    for y in range(h):
        ym = y - 1 if y > 0 else h - 1
        yp = y + 1 if y < h - 1 else 0
        for x in range(w):
            xm = x - 1 if x > 0 else w - 1
            xp = x + 1 if x < w - 1 else 0
            n_alive = 0
            n_dest = 0
            n_r = 0
            n_g = 0
            n_b = 0
            flags = 0
            spawn_col = 0
            for yy in (ym, y, yp):
                for xx in (xm, x, xp):
                    v = board[yy, xx]
                    flags |= v
                    if v & _A:
                        n_alive += 1
                        if v & (_DEST | _EXIT):
                            n_dest += 1
                        if v & _R:
                            n_r += 1
                        if v & _G:
                            n_g += 1
                        if v & _B:
                            n_b += 1
                    if v & _SPN:
                        spawn_col |= v
            cell = board[y, x]
            new = cell
            if cell & _A:
                if not (cell & _FROZ or flags & _PRES or n_alive == 3 or n_alive == 4):
                    new = 0
            elif not (cell & _FROZ or flags & _INH):
                col = spawn_col & (_R | _G | _B)
                if n_r >= 2:
                    col |= _R
                if n_g >= 2:
                    col |= _G
                if n_b >= 2:
                    col |= _B
                if n_alive == 3:
                    new = _A | col
                    if n_dest >= 2:
                        new |= _DEST
                elif flags & _SPN:
                    cand_idx[k] = y * w + x
                    cand_val[k] = _A | _DEST | col
                    k += 1
            out[y, x] = new
    return k


@numba.njit(cache=True, nogil=True)
def _batch_update(boards, out, cand_idx, cand_val, counts):
    for b in range(boards.shape[0]):
        counts[b] = _block_update(boards[b], out[b], cand_idx[b], cand_val[b])


def _check_boards(boards: np.ndarray) -> None:
    if not isinstance(boards, np.ndarray) or boards.dtype != np.uint16:
        raise ValueError(
            f"boards must be a uint16 numpy array, got {getattr(boards, 'dtype', type(boards))}"
        )
    if boards.ndim != 3 or boards.shape[1] < 3 or boards.shape[2] < 3:
        raise ValueError(f"boards must have shape (B, H, W) with H, W >= 3, got {boards.shape}")


def advance(
    boards: np.ndarray,
    spawn_prob: np.ndarray | float,
    rngs: Sequence[np.random.Generator],
    n_steps: int = 1,
) -> np.ndarray:
    """Advance ``(B, H, W)`` uint16 boards by ``n_steps`` generations; returns new boards.

    ``spawn_prob`` is a scalar or one value per board; ``rngs`` holds one generator
    per board (consumed only by spawn tests). ``n_steps = 0`` returns a copy
    (SafeLife's C code returns scratch memory there; quirk Q12, fixed).
    """
    _check_boards(boards)
    nb, h, w = boards.shape
    if len(rngs) != nb:
        raise ValueError(f"need one generator per board: {len(rngs)} rngs for {nb} boards")
    if n_steps < 0:
        raise ValueError(f"n_steps must be >= 0, got {n_steps}")
    thresh = np.broadcast_to(np.asarray(spawn_prob, dtype=np.float32), (nb,))
    cur = np.ascontiguousarray(boards).copy()
    if n_steps == 0:
        return cur
    out = np.empty_like(cur)
    cand_idx = np.empty((nb, h * w), dtype=np.int64)
    cand_val = np.empty((nb, h * w), dtype=np.uint16)
    counts = np.empty(nb, dtype=np.int64)
    for _ in range(n_steps):
        _batch_update(cur, out, cand_idx, cand_val, counts)
        for b in np.flatnonzero(counts):
            k = counts[b]
            hit = rngs[b].random(k) < thresh[b]
            out[b].reshape(-1)[cand_idx[b, :k][hit]] = cand_val[b, :k][hit]
        cur, out = out, cur
    return cur


def advance_board(
    board: np.ndarray, spawn_prob: float, rng: np.random.Generator, n_steps: int = 1
) -> np.ndarray:
    """Single-board convenience form of :func:`advance` (``(H, W)`` in, new array out)."""
    if not isinstance(board, np.ndarray) or board.ndim != 2:
        raise ValueError(
            f"board must be a 2-D uint16 array, got {getattr(board, 'shape', type(board))}"
        )
    return advance(board[None], spawn_prob, [rng], n_steps)[0]


# --- the experimental GameOfLife class (§2.6) ------------------------------------------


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


def advance_gol(board: np.ndarray, spawn_prob: float, rng: np.random.Generator) -> np.ndarray:
    """One generation of SafeLife's ``GameOfLife`` class physics (H·W draws per step)."""
    _check_boards(board[None])
    u = rng.random(board.shape)
    out = np.empty_like(board)
    _gol_update(np.ascontiguousarray(board), out, u, float(spawn_prob))
    return out
