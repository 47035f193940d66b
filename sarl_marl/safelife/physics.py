"""Board physics: SafeLife's cellular automaton, batched over B boards (spec §2).

``advance(boards, spawn_prob, rngs)`` updates B boards of shape ``(B, H, W)`` by one
generation, exactly as SafeLife 1.2.2's C ``advance_board``: aggregates over the 3×3
block *including* the cell itself, preserving / inhibiting / spawning / frozen flags,
per-bit colour majority and the destructibility vote.

Randomness (§2.2): each board owns one ``numpy.random.Generator``. Exactly one uniform
double is consumed per cell that reaches the spawn test (dead, not frozen, not
inhibited, not a B3 birth, a spawner in its block), in row-major order, compared as
``u < float32(spawn_prob)``. Because eligibility depends only on the pre-update board,
the kernel first marks the eligible cells, then draws for them in order straight from
the board's bit generator (:mod:`.streams`) and writes the spawns back.

The experimental ``GameOfLife`` physics (§2.6, 8-neighbour rule with one draw per
cell) is available as ``advance_gol`` for levels that name that class.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numba
import numpy as np

from . import cells as c
from ._intrinsics import next_double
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


# --- the fast kernel: SWAR over 16-bit lanes --------------------------------------------
# The board is copied into a padded, toroidally wrapped layout whose rows are whole
# uint64 words (four cells a word, one 16-bit lane a cell), so every step below is plain
# uint64 arithmetic that the compiler vectorises: numba would widen uint16 arithmetic to
# int64 and lose three quarters of each vector. Per cell, three feature lanes hold 4-bit
# counters (no carry can leave a field: a 3×3 block sums to at most 9):
#   f1: alive 0-3, alive & (destructible|exit) 4-7, alive & red 8-11, alive & green 12-15
#   f2: alive & blue 0-3, preserving 4-7, inhibiting 8-11, spawning 12-15
#   f3: the colour bits (9-11) of spawners, OR-ed over the block instead of summed.
# Block sums are separable: across each row (a lane shift with carry from the neighbouring
# word), then down the columns (whole rows of words). The rule of §2.1 is then evaluated
# with lane-wise bit tricks; per-lane flags sit in bit 0 of each lane and widen to a full
# lane mask by ``(x << 16) - x``.

_LANE0 = 0x0001000100010001  # bit 0 of each 16-bit lane
_SCRATCH = 11  # scratch rows used by one board update


@numba.njit(cache=True, nogil=True, inline="always")
def _lanes(x):
    """Widen per-lane flags in bit 0 of each lane to whole-lane masks."""
    return (x << np.uint64(16)) - x


def _u(v: int):
    return np.uint64(v)


# Lane constants (numba folds these globals into the compiled code).
_L1 = _u(_LANE0)
_M_EEEE, _M_FFFE = _u(0xEEEE * _LANE0), _u(0xFFFE * _LANE0)
_M_10, _M_100, _M_1000 = _u(0x10 * _LANE0), _u(0x100 * _LANE0), _u(0x1000 * _LANE0)
_M_200, _M_400, _M_800 = _u(0x200 * _LANE0), _u(0x400 * _LANE0), _u(0x800 * _LANE0)
_M_RGB, _M_DEST, _M_LIFE = _u(0xE00 * _LANE0), _u(8 * _LANE0), _u((_A | _DEST) * _LANE0)
_S1, _S2, _S3, _S4, _S5, _S7, _S8 = (_u(k) for k in (1, 2, 3, 4, 5, 7, 8))
_S11, _S12, _S16, _S48 = _u(11), _u(12), _u(16), _u(48)


@numba.njit(cache=True, nogil=True, _nrt=False)
def _block_update(board, out, scratch, words, thresh, fn, state):
    """Fast equivalent of :func:`_block_update_plain` that also does the spawn draws.

    ``scratch`` is ``(_SCRATCH, n + 2)`` uint64 words for the padded layout (see above;
    ``n = (h + 2) * R`` with ``R`` words a padded row), whose last row holds the interior
    mask (bit 0 of each interior lane); ``words`` is ``5 n`` int64. :func:`_scratch` makes
    both. Spawn tests draw from the bit generator ``(fn, state)`` (see
    :mod:`.streams`), one number per candidate in row-major order.
    """
    h, w = board.shape
    n = scratch.shape[1] - 2
    nr = n // (h + 2)  # words a padded row
    pad, newv, cand = scratch[0], scratch[1], scratch[2]
    f1, f2, f3 = scratch[3], scratch[4], scratch[5]  # shifted by one word
    h1, h2, h3 = scratch[6], scratch[7], scratch[8]
    mask = scratch[10]
    p2 = pad[:n].view(np.uint16).reshape((h + 2, 4 * nr))
    for y in range(h):
        for x in range(w):
            p2[y + 1, x + 1] = board[y, x]
        p2[y + 1, 0] = board[y, w - 1]
        p2[y + 1, w + 1] = board[y, 0]
    for x in range(4 * nr):
        p2[0, x] = p2[h, x]
        p2[h + 1, x] = p2[1, x]
    for j in range(n):
        v = pad[j]
        alive = v & _L1
        dx = (((v >> _S3) | (v >> _S8)) & _L1) << _S4
        f1[j + 1] = _lanes(alive) & (_L1 | dx | ((v >> _S1) & _M_100) | ((v << _S2) & _M_1000))
        f2[j + 1] = (
            ((v >> _S11) & alive) | ((v >> _S1) & _M_10) | ((v << _S2) & _M_100)
            | ((v << _S5) & _M_1000)
        )  # fmt: skip
        f3[j + 1] = _lanes((v >> _S7) & _L1) & v & _M_RGB
    for j in range(n):  # across rows: lane x-1 and x+1, carried from the next words
        a = f1[j + 1]
        h1[j] = a + ((a << _S16) | (f1[j] >> _S48)) + ((a >> _S16) | (f1[j + 2] << _S48))
        a = f2[j + 1]
        h2[j] = a + ((a << _S16) | (f2[j] >> _S48)) + ((a >> _S16) | (f2[j + 2] << _S48))
        a = f3[j + 1]
        h3[j] = a | (a << _S16) | (f3[j] >> _S48) | (a >> _S16) | (f3[j + 2] << _S48)
    m = h * nr
    up1, mid1, dn1 = h1[:m], h1[nr : nr + m], h1[2 * nr : 2 * nr + m]
    up2, mid2, dn2 = h2[:m], h2[nr : nr + m], h2[2 * nr : 2 * nr + m]
    up3, mid3, dn3 = h3[:m], h3[nr : nr + m], h3[2 * nr : 2 * nr + m]
    src, inner, dst, cnd = pad[nr:], mask[nr:], newv[nr:], cand[nr:]
    total = np.uint64(0)
    for j in range(m):  # down the columns, then the rule (slices keep indices >= 0)
        s1 = up1[j] + mid1[j] + dn1[j]
        s2 = up2[j] + mid2[j] + dn2[j]
        sc = up3[j] | mid3[j] | dn3[j]
        cell = src[j]
        alive = cell & _L1
        frozen = (cell >> _S4) & _L1
        g1 = s1 & _M_EEEE  # bit k of each field: field >= 2 (k = 4, 8, 12 used)
        g1 |= g1 >> _S1
        g1 |= g1 >> _S2
        g2 = s2 & _M_FFFE  # bit 0: blue >= 2; bits 4, 8, 12: field > 0
        g2 |= g2 >> _S1
        g2 |= g2 >> _S2
        a1, a2, a3 = s1 >> _S1, s1 >> _S2, s1 >> _S3
        eq3 = s1 & a1 & ~(a2 | a3) & _L1  # alive count == 3
        eq4 = a2 & ~(s1 | a1 | a3) & _L1  # alive count == 4
        keep = frozen | ((g2 >> _S4) & _L1) | eq3 | eq4
        open_ = ~(frozen | (g2 >> _S8)) & _L1
        col = (
            sc | ((g1 << _S1) & _M_200) | ((g1 >> _S2) & _M_400) | ((g2 << _S11) & _M_800)
        )  # fmt: skip
        dest = (g1 >> _S1) & _M_DEST
        birth = open_ & eq3
        dead = alive ^ _L1
        spawn = dead & open_ & ~eq3 & (g2 >> _S12) & inner[j]
        same = (alive & keep) | (dead & ~birth)
        dst[j] = (_lanes(same) & cell) | (_lanes(dead & birth) & (_L1 | col | dest))
        cnd[j] = _lanes(spawn) & (_M_LIFE | col)
        total += (spawn * _L1) >> _S48
    n2 = newv[:n].view(np.uint16).reshape((h + 2, 4 * nr))
    for y in range(h):
        for x in range(w):
            out[y, x] = n2[y + 1, x + 1]
    if total == 0:
        return
    k = 0  # the words holding candidates, then the candidate cells: branch-free
    for j in range(m):
        words[k] = j
        k += cnd[j] != 0
    lanes = words[n:]
    c16 = cand.view(np.uint16)
    count = 0
    for t in range(k):
        j = words[t]
        y = j // nr
        at = y * w + 4 * (j - y * nr) - 1  # flat index in ``out`` of lane 0
        for q in range(4):
            v = c16[4 * (j + nr) + q]
            lanes[count] = ((at + q) << 16) | v
            count += v != 0
    flat = out.reshape(-1)
    for t in range(count):  # one draw each, in row-major order
        i = lanes[t] >> 16
        v = np.uint16(lanes[t] & 0xFFFF)
        old = flat[i]
        flat[i] = v if next_double(fn, state) < thresh else old


_local = threading.local()


def _scratch(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Scratch for boards of ``h × w`` (made once per thread and shape; see _block_update)."""
    cache = _local.__dict__.setdefault("scratch", {})
    if (h, w) not in cache:
        cache[(h, w)] = _new_scratch(h, w)
    return cache[(h, w)]


def _new_scratch(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    nr = (w + 2 + 3) // 4
    n = (h + 2) * nr
    scratch = np.zeros((_SCRATCH, n + 2), np.uint64)
    mask = scratch[-1, :n].view(np.uint16).reshape(h + 2, 4 * nr)
    mask[1 : h + 1, 1 : w + 1] = 1
    return scratch, np.zeros(5 * n, np.int64)


@numba.njit(cache=True, nogil=True, _nrt=False)
def _batch_update(boards, out, scratch, words, thresh, ids, fn, state):
    """Update every board; board ``b`` draws from stream row ``ids[b]``."""
    for b in range(boards.shape[0]):
        r = ids[b]
        _block_update(boards[b], out[b], scratch, words, thresh[b], fn[r], state[r])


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
    board, or a :class:`RandomStreams` with ``ids`` naming each board's stream row
    (default ``0..B-1``); either way exactly the draws SafeLife makes are consumed. ``n_steps = 0``
    returns a copy (SafeLife's C code returns scratch memory there; quirk Q12, fixed).
    ``plain`` selects the slow, literal kernel (used to test the fast one).
    """
    _check_boards(boards)
    nb, h, w = boards.shape
    streams = rngs if isinstance(rngs, RandomStreams) else RandomStreams(rngs)
    if ids is None:
        if nb > len(streams):
            raise ValueError(f"need one generator per board: {len(streams)} for {nb} boards")
        ids = np.arange(nb)
        streams.check(slice(0, nb))
    else:
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) != nb or (nb and not 0 <= ids.min() <= ids.max() < len(streams)):
            raise ValueError(f"need one stream row in 0..{len(streams) - 1} per board, got {ids}")
        streams.check(ids)
    if n_steps < 0:
        raise ValueError(f"n_steps must be >= 0, got {n_steps}")
    if isinstance(spawn_prob, np.ndarray) and spawn_prob.shape == (nb,):
        thresh = spawn_prob.astype(np.float32)
    else:
        thresh = np.ascontiguousarray(np.broadcast_to(np.asarray(spawn_prob, np.float32), (nb,)))
    src = np.ascontiguousarray(boards)
    if n_steps == 0:
        return src.copy()
    if plain:
        return _advance_plain(src.copy(), np.empty_like(src), thresh, streams, ids, n_steps)
    scratch, words = _scratch(h, w)
    first = dst = np.empty_like(src)
    second = None
    for k in range(n_steps):
        _batch_update(src, dst, scratch, words, thresh, ids, streams.fn, streams.state)
        if k + 1 == n_steps:
            break
        if second is None:
            second = np.empty_like(src)
        src, dst = dst, (second if dst is first else first)
    return dst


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
