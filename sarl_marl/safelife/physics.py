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
from .gameoflife import advance_gol
from .streams import RandomStreams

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
def _block_update_plain(board, out, cand_idx, cand_val):
    """One SafeLifeGame generation of one ``(H, W)`` board into ``out`` (plain form).

    A direct transcription of the rule table of §2.1, kept as the readable reference
    that the fast kernel below is tested against.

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


# --- the fast kernel: packed 3×3 block sums ---------------------------------------------
# Each cell value maps (by a 65536-entry table) to a uint64 of 4-bit counters; summing
# those over the 3×3 block (separably: rows, then columns) gives every aggregate of §2.1
# at once. Fields (bit offset): alive 0, alive & (destructible|exit) 4, alive & r/g/b
# 8/12/16, preserving 20, inhibiting 24, spawning 28, spawning & r/g/b 32/36/40.


def _feature_table() -> np.ndarray:
    v = np.arange(1 << 16, dtype=np.uint64)
    alive = (v & _A) != 0
    spawn = (v & _SPN) != 0
    fields = [
        alive,
        alive & ((v & (_DEST | _EXIT)) != 0),
        alive & ((v & _R) != 0),
        alive & ((v & _G) != 0),
        alive & ((v & _B) != 0),
        (v & _PRES) != 0,
        (v & _INH) != 0,
        spawn,
        spawn & ((v & _R) != 0),
        spawn & ((v & _G) != 0),
        spawn & ((v & _B) != 0),
    ]
    table = np.zeros(1 << 16, dtype=np.uint64)
    for i, f in enumerate(fields):
        table |= f.astype(np.uint64) << np.uint64(4 * i)
    return table


_FEATURES = _feature_table()


@numba.njit(cache=True, nogil=True, inline="always")
def _color_vote(s):
    col = np.uint16(0)
    if (s >> 8) & 15 >= 2 or (s >> 32) & 15:
        col |= _R
    if (s >> 12) & 15 >= 2 or (s >> 36) & 15:
        col |= _G
    if (s >> 16) & 15 >= 2 or (s >> 40) & 15:
        col |= _B
    return col


@numba.njit(cache=True, nogil=True)
def _block_update(board, out, table, rows, cand, thresh, buf, start, avail):
    """Fast equivalent of :func:`_block_update_plain` that also does the spawn draws.

    The per-cell rule is written without branches (selects), which matters more for
    speed than skipping empty cells. Spawn tests then take uniforms
    ``buf[start:start + avail]`` in row-major order. Returns the number of draws the
    board needed; if that exceeds ``avail`` the caller must supply more numbers and run
    the board again (the output is incomplete).
    """
    h, w = board.shape
    for y in range(h):
        row = board[y]
        left = table[row[w - 1]]
        mid = table[row[0]]
        for x in range(w - 1):
            right = table[row[x + 1]]
            rows[y, x] = left + mid + right
            left = mid
            mid = right
        rows[y, w - 1] = left + mid + table[row[0]]
    total = 0
    for y in range(h):
        up = rows[y - 1 if y > 0 else h - 1]
        here = rows[y]
        down = rows[y + 1 if y < h - 1 else 0]
        src = board[y]
        dst = out[y]
        cnd = cand[y]
        for x in range(w):
            s = up[x] + here[x] + down[x]
            cell = src[x]
            n = s & 15
            alive = (cell & _A) != 0
            frozen = (cell & _FROZ) != 0
            keep = frozen | ((s >> 20) & 15 != 0) | (n == 3) | (n == 4)
            open_ = (not frozen) & ((s >> 24) & 15 == 0)
            col = _color_vote(s)
            dest = np.uint16(_DEST) if (s >> 4) & 15 >= 2 else np.uint16(0)
            birth = open_ & (n == 3)
            spawn = (not alive) & open_ & (n != 3) & ((s >> 28) & 15 != 0)
            dead_new = (np.uint16(_A) | col | dest) if birth else cell
            dst[x] = (cell if keep else np.uint16(0)) if alive else dead_new
            cnd[x] = (np.uint16(_A | _DEST) | col) if spawn else np.uint16(0)
            total += spawn
    if total == 0:
        return 0
    need = 0
    for y in range(h):
        for x in range(w):
            v = cand[y, x]
            if v:
                if need < avail and buf[start + need] < thresh:
                    out[y, x] = v
                need += 1
    return need


@numba.njit(cache=True, nogil=True)
def _batch_update(boards, out, table, thresh, ids, buf, pos, fill, need):
    """Update every board; board ``b`` draws from stream row ``ids[b]``.

    ``need[b]`` is 0 when the board is done (its stream position advanced), otherwise
    the number of draws it needs (and it must be rerun with more numbers).
    """
    h, w = boards.shape[1:]
    rows = np.empty((h, w), np.uint64)
    cand = np.empty((h, w), np.uint16)
    for b in range(boards.shape[0]):
        r = ids[b]
        avail = fill[r] - pos[r]
        k = _block_update(boards[b], out[b], table, rows, cand, thresh[b], buf[r], pos[r], avail)
        if k <= avail:
            pos[r] += k
            need[b] = 0
        else:
            need[b] = k


@numba.njit(cache=True, nogil=True)
def _batch_update_plain(boards, out, cand_idx, cand_val, counts):
    for b in range(boards.shape[0]):
        counts[b] = _block_update_plain(boards[b], out[b], cand_idx[b], cand_val[b])


def _check_boards(boards: np.ndarray) -> None:
    if not isinstance(boards, np.ndarray) or boards.dtype != np.uint16:
        raise ValueError(
            f"boards must be a uint16 numpy array, got {getattr(boards, 'dtype', type(boards))}"
        )
    if boards.ndim != 3 or boards.shape[1] < 3 or boards.shape[2] < 3:
        raise ValueError(f"boards must have shape (B, H, W) with H, W >= 3, got {boards.shape}")


def _exact_streams(rngs: Sequence[np.random.Generator]) -> RandomStreams:
    """Streams that draw nothing ahead: boards ask for numbers only when they need them."""
    return RandomStreams(rngs, capacity=0)


def advance(
    boards: np.ndarray,
    spawn_prob: np.ndarray | float,
    rngs: Sequence[np.random.Generator] | RandomStreams,
    n_steps: int = 1,
    plain: bool = False,
    ids: np.ndarray | None = None,
) -> np.ndarray:
    """Advance ``(B, H, W)`` uint16 boards by ``n_steps`` generations; returns new boards.

    ``spawn_prob`` is a scalar or one value per board. ``rngs`` is one Generator per
    board (exactly the draws SafeLife makes are consumed), or a :class:`RandomStreams`
    with ``ids`` naming each board's stream row (default ``0..B-1``). ``n_steps = 0``
    returns a copy (SafeLife's C code returns scratch memory there; quirk Q12, fixed).
    ``plain`` selects the slow, literal kernel (used to test the fast one).
    """
    _check_boards(boards)
    nb, h, w = boards.shape
    streams = rngs if isinstance(rngs, RandomStreams) else _exact_streams(rngs)
    ids = np.arange(nb) if ids is None else np.asarray(ids, dtype=np.int64)
    if len(ids) != nb or (nb and ids.max() >= len(streams)):
        raise ValueError(f"need one generator per board: {len(streams)} streams for {nb} boards")
    if n_steps < 0:
        raise ValueError(f"n_steps must be >= 0, got {n_steps}")
    thresh = np.ascontiguousarray(np.broadcast_to(np.asarray(spawn_prob, np.float32), (nb,)))
    src = np.ascontiguousarray(boards)
    if n_steps == 0:
        return src.copy()
    if plain:
        return _advance_plain(src.copy(), np.empty_like(src), thresh, streams, ids, n_steps)
    need = np.empty(nb, np.int64)
    first = dst = np.empty_like(src)
    second = None
    for k in range(n_steps):
        _step_into(src, dst, thresh, streams, ids, need)
        if k + 1 == n_steps:
            break
        if second is None:
            second = np.empty_like(src)
        src, dst = dst, (second if dst is first else first)
    return dst


def _step_into(src, dst, thresh, streams: RandomStreams, ids, need) -> None:
    h, w = src.shape[1:]
    if streams.capacity > 0:
        streams.ensure(ids, h * w)
    _batch_update(src, dst, _FEATURES, thresh, ids, streams.buf, streams.pos, streams.fill, need)
    starved = np.flatnonzero(need)
    if len(starved):  # exact mode: draw exactly what each board asked for, rerun it
        for b in starved:
            streams.exact_fill(ids[b], need[b])
        sub = np.empty((len(starved), h, w), np.uint16)
        _batch_update(src[starved], sub, _FEATURES, thresh[starved], ids[starved],
                      streams.buf, streams.pos, streams.fill, need[: len(starved)])  # fmt: skip
        dst[starved] = sub


def _advance_plain(cur, out, thresh, streams, ids, n_steps):
    nb, h, w = cur.shape
    cand_idx = np.empty((nb, h * w), dtype=np.int64)
    cand_val = np.empty((nb, h * w), dtype=np.uint16)
    counts = np.empty(nb, dtype=np.int64)
    for _ in range(n_steps):
        _batch_update_plain(cur, out, cand_idx, cand_val, counts)
        for b in np.flatnonzero(counts):
            k = counts[b]
            hit = streams.take(ids[b], k) < thresh[b]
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


__all__ = ["RandomStreams", "advance", "advance_board", "advance_gol"]
