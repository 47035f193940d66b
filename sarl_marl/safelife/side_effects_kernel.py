"""Occupancy rollouts for the side-effect score on bit planes (numba).

A board of width W ≤ 63 is held as 11 planes of H machine words (bit x of word y =
cell (y, x)): alive, agent, destructible, frozen, preserving, inhibiting, spawning,
exit, red, green, blue. One generation (spec §2.1) is computed with bit-sliced adders
over the 3×3 block *including* the cell: block count N (survive on 3 or 4, born on 3),
"any" masks for preserving / inhibiting / spawning (and a spawner's colours), and
"at least two alive parents" for destructible-or-exit and each colour bit. Spawn
candidates draw one double each from the board's generator in row-major order
(``u < float32(p)``), exactly as ``physics.advance``. Bits not modelled here
(pushable, pullable, orientation, bit 14) never influence physics or occupancy.

Generations are computed in place, row by row, from per-row horizontal sums kept
from the previous generation; only rows that changed get their sums rebuilt, and a
row whose three-row neighbourhood did not change and that had no spawn candidates is
skipped outright (its content cannot change and it draws nothing). The ORs of the
preserving / inhibiting / spawning planes are rebuilt only when such a cell changes.

Occupancy counts (cells alive without agent / exit / frozen, per colour) follow cell
lives: a live cell keeps its value until it dies, so each countable cell adds, once,
the number of counted generations from its birth to its death (or the end).

Deterministic boards (no spawning bit) end in a cycle; Brent's
algorithm finds it by comparing the full plane state, after which the remaining steps
are accounted exactly (jump over whole cycles before counting; replay one cycle with
per-step weights while counting).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from . import cells as c
from . import physics

MAX_WIDTH = 63
_BITS = np.array(
    [c.ALIVE, c.AGENT, c.DESTRUCTIBLE, c.FROZEN, c.PRESERVING, c.INHIBITING, c.SPAWNING,
     c.EXIT, c.COLOR_R, c.COLOR_G, c.COLOR_B],
    dtype=np.uint16,
)  # fmt: skip
_NPL = len(_BITS)
_A, _AG, _DE, _FR, _PR, _IN, _SP, _EX, _R, _G, _B = range(_NPL)
MODELLED_BITS = int(np.bitwise_or.reduce(_BITS))
_U1 = np.uint64(1)


@numba.njit(cache=True, nogil=True)
def to_planes(board, bits):
    h, w = board.shape
    planes = np.zeros((bits.shape[0], h), dtype=np.uint64)
    for y in range(h):
        for x in range(w):
            v = board[y, x]
            for p in range(bits.shape[0]):
                if v & bits[p]:
                    planes[p, y] |= np.uint64(1) << np.uint64(x)
    return planes


@numba.njit(cache=True, nogil=True)
def from_planes(planes, bits, w):
    h = planes.shape[1]
    board = np.zeros((h, w), dtype=np.uint16)
    for y in range(h):
        for x in range(w):
            for p in range(bits.shape[0]):
                if (planes[p, y] >> np.uint64(x)) & np.uint64(1):
                    board[y, x] |= bits[p]
    return board


@numba.njit(inline="always")
def _hsum(p, w, mask):
    left = ((p << np.uint64(1)) | (p >> np.uint64(w - 1))) & mask
    right = ((p >> np.uint64(1)) | (p << np.uint64(w - 1))) & mask
    return p ^ left ^ right, (p & left) | (right & (p ^ left))


@numba.njit(inline="always")
def _hor(p, w, mask):
    return (
        p
        | (p << np.uint64(1))
        | (p >> np.uint64(w - 1))
        | (p >> np.uint64(1))
        | (p << np.uint64(w - 1))
    ) & mask


@numba.njit(inline="always")
def _ge2(s, y0, y1, y2, lo, hi):
    a, b, d = s[lo, y0], s[lo, y1], s[lo, y2]
    return s[hi, y0] | s[hi, y1] | s[hi, y2] | (a & b) | (a & d) | (b & d)


@numba.njit(cache=True, nogil=True)
def _row_sums(pl, hs, y, w, mask):
    """hs[0..9, y] = (lo, hi) horizontal 3-sums of alive, alive&(dest|exit), alive&r/g/b."""
    a = pl[_A, y]
    hs[0, y], hs[1, y] = _hsum(a, w, mask)
    hs[2, y], hs[3, y] = _hsum(a & (pl[_DE, y] | pl[_EX, y]), w, mask)
    hs[4, y], hs[5, y] = _hsum(a & pl[_R, y], w, mask)
    hs[6, y], hs[7, y] = _hsum(a & pl[_G, y], w, mask)
    hs[8, y], hs[9, y] = _hsum(a & pl[_B, y], w, mask)


@numba.njit(cache=True, nogil=True)
def _static_ors(pl, st, tmp, w, mask):
    """st[0..5, y] = 3x3-block ORs of preserving, inhibiting, spawning, spawning&r/g/b."""
    h = pl.shape[1]
    for y in range(h):
        sp = pl[_SP, y]
        tmp[0, y] = _hor(pl[_PR, y], w, mask)
        tmp[1, y] = _hor(pl[_IN, y], w, mask)
        tmp[2, y] = _hor(sp, w, mask)
        tmp[3, y] = _hor(sp & pl[_R, y], w, mask)
        tmp[4, y] = _hor(sp & pl[_G, y], w, mask)
        tmp[5, y] = _hor(sp & pl[_B, y], w, mask)
    for y in range(h):
        y0 = y - 1 if y > 0 else h - 1
        y2 = y + 1 if y < h - 1 else 0
        for i in range(6):
            st[i, y] = tmp[i, y0] | tmp[i, y] | tmp[i, y2]


@numba.njit(inline="always")
def _neighbour_counts(hs, y0, y, y2):
    """Masks of cells whose 3x3 block holds exactly 3, and 3 or 4, alive cells."""
    a0, a1, b0, b1, d0, d1 = hs[0, y0], hs[1, y0], hs[0, y], hs[1, y], hs[0, y2], hs[1, y2]
    t0 = a0 ^ b0
    k = a0 & b0
    t1 = a1 ^ b1 ^ k
    t2 = (a1 & b1) | (k & (a1 ^ b1))
    u0 = t0 ^ d0
    k = t0 & d0
    u1 = t1 ^ d1 ^ k
    k = (t1 & d1) | (k & (t1 ^ d1))
    u2 = t2 ^ k
    u3 = t2 & k
    n3 = u0 & u1 & ~u2 & ~u3
    return n3, (n3 | (~u0 & ~u1 & u2)) & ~u3


@numba.njit(inline="always")
def _draw(cand, thr, rng):
    """One double per candidate, low bit (column) first: the cells that spawn."""
    spawn = np.uint64(0)
    while cand:
        low = cand & (~cand + np.uint64(1))
        cand ^= low
        if rng.random() < thr:
            spawn |= low
    return spawn


@numba.njit(inline="always")
def _write_born(pl, hs, st, y0, y, y2, born, spawn, birth):
    pl[_A, y] |= born
    pl[_DE, y] |= (birth & _ge2(hs, y0, y, y2, 2, 3)) | spawn
    for i in range(3):
        col = _ge2(hs, y0, y, y2, 4 + 2 * i, 5 + 2 * i) | st[3 + i, y]
        pl[_R + i, y] |= born & col


_DEBRUIJN = np.uint64(0x03F79D71B4CB0A89)
_DEBRUIJN_POS = np.zeros(64, dtype=np.int64)
for _i in range(64):
    _DEBRUIJN_POS[((1 << _i) * 0x03F79D71B4CB0A89 >> 58) & 63] = _i


@numba.njit(inline="always")
def _bit_index(low):
    """Index of the single set bit of ``low``."""
    return _DEBRUIJN_POS[(low * _DEBRUIJN) >> np.uint64(58)]


@numba.njit(inline="always")
def _close_lives(pl, y, m, counts, start, cum):
    """Cells ``m`` of row ``y`` end their lives: add the counted weight they were alive."""
    r, g, b = pl[_R, y], pl[_G, y], pl[_B, y]
    while m:
        low = m & (~m + np.uint64(1))
        m ^= low
        x = _bit_index(low)
        sx = np.uint64(x)
        col = ((r >> sx) & _U1) | (((g >> sx) & _U1) << _U1) | (((b >> sx) & _U1) << np.uint64(2))
        counts[y, x, col] += cum - start[y, x]


@numba.njit(inline="always")
def _open_lives(y, m, start, cum):
    while m:
        low = m & (~m + np.uint64(1))
        m ^= low
        start[y, _bit_index(low)] = cum


@numba.njit(cache=True, nogil=True)
def _sweep(pl, hs, st, chg, cnd, counts, start, cum, w, mask, thr, rng):
    """One generation of planes ``pl``, in place (spec §2.1).

    ``hs`` / ``st`` hold the pre-generation row sums and static ORs, so rows can be
    rewritten as the sweep goes. A row whose 3-row neighbourhood did not change in
    the last generation (``chg``) and that had no spawn candidates (``cnd``) keeps its
    content and draws nothing. A countable cell that dies adds the counted weight
    accumulated since its birth (``cum - start``) to ``counts``; a born cell records
    ``start = cum``. Updates ``chg`` / ``cnd``; returns True if a
    preserving / inhibiting / spawning cell changed (static ORs must be rebuilt).
    """
    h = pl.shape[1]
    moved = False
    first_chg = chg[0]
    prev = chg[h - 1]
    for y in range(h):
        y0 = y - 1 if y > 0 else h - 1
        y2 = y + 1 if y < h - 1 else 0
        here = chg[y]
        below = chg[y2] if y2 != 0 else first_chg
        if not (prev or here or below or cnd[y]):
            prev = here
            continue
        prev = here
        n3, n34 = _neighbour_counts(hs, y0, y, y2)
        alive, froz = pl[_A, y], pl[_FR, y]
        die = alive & ~froz & ~st[0, y] & ~n34
        free = ~alive & ~froz & ~st[1, y] & mask
        birth = free & n3
        cand = free & ~n3 & st[2, y]
        cnd[y] = cand != 0
        spawn = np.uint64(0)
        if cand:
            spawn = _draw(cand, thr, rng)
        born = birth | spawn
        ch = die | born
        chg[y] = ch != 0
        if not ch:
            continue
        if cum > 0:  # before any counted generation every start is 0: nothing to do
            _close_lives(pl, y, die & ~(pl[_AG, y] | pl[_EX, y]), counts, start, cum)
            _open_lives(y, born, start, cum)
        if ch & (pl[_PR, y] | pl[_IN, y] | pl[_SP, y]):
            moved = True
        keep = ~ch
        for p in range(pl.shape[0]):
            pl[p, y] &= keep
        if born:
            _write_born(pl, hs, st, y0, y, y2, born, spawn, birth)
    return moved


@numba.njit(cache=True, nogil=True)
def _refresh(pl, hs, st, tmp, chg, moved, w, mask):
    """Rebuild the row sums of the rows that changed (and the static ORs if needed)."""
    for y in range(pl.shape[1]):
        if chg[y]:
            _row_sums(pl, hs, y, w, mask)
    if moved:
        _static_ors(pl, st, tmp, w, mask)


@numba.njit(cache=True, nogil=True)
def _equal(p, q):
    for i in range(p.shape[0]):
        for y in range(p.shape[1]):
            if p[i, y] != q[i, y]:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def rollout(pl, w, thr, rng, skip, n, deterministic):
    """Advance planes ``pl`` ``skip`` generations, then count ``n``: counts (H, W, 8).

    Counting follows cell lives: a live cell keeps its value until it dies, so each
    countable cell adds, when it dies or at the end, the total weight of the counted
    generations since its birth (``cum`` is that running total; ``start`` holds its
    value at each cell's birth).
    """
    h = pl.shape[1]
    mask = (np.uint64(1) << np.uint64(w)) - np.uint64(1)
    counts = np.zeros((h, w, 8), dtype=np.int64)
    start = np.zeros((h, w), dtype=np.int64)
    hs = np.zeros((10, h), dtype=np.uint64)
    st = np.zeros((6, h), dtype=np.uint64)
    tmp = np.zeros((6, h), dtype=np.uint64)
    chg = np.ones(h, dtype=np.bool_)
    cnd = np.zeros(h, dtype=np.bool_)
    cum = 0
    cur = pl.copy()
    for y in range(h):
        _row_sums(cur, hs, y, w, mask)
    _static_ors(cur, st, tmp, w, mask)
    saved = cur.copy()
    power, lam, period = 1, 0, 0
    k, end = 0, skip + n
    while k < end:
        if period > 0 and k < skip:
            k += ((skip - k) // period) * period
            if k == skip:
                continue
        elif period > 0:
            q = (end - k) // period
            r = (end - k) % period
            for i in range(1, period + 1):
                moved = _sweep(cur, hs, st, chg, cnd, counts, start, cum, w, mask, thr, rng)
                _refresh(cur, hs, st, tmp, chg, moved, w, mask)
                cum += q + (1 if i <= r else 0)
            break
        moved = _sweep(cur, hs, st, chg, cnd, counts, start, cum, w, mask, thr, rng)
        _refresh(cur, hs, st, tmp, chg, moved, w, mask)
        k += 1
        if k > skip:
            cum += 1
        if deterministic and period == 0:
            lam += 1
            if _equal(cur, saved):
                period = lam
            elif lam == power:
                saved[:] = cur
                power *= 2
                lam = 0
    for y in range(h):
        _close_lives(cur, y, cur[_A, y] & ~(cur[_AG, y] | cur[_EX, y] | cur[_FR, y]), counts,
                     start, cum)  # fmt: skip
    return counts, cur


def occupancy_planes(
    boards: np.ndarray,
    thresh: np.ndarray,
    rngs: Sequence[np.random.Generator],
    num_samples: int,
    skip: np.ndarray,
) -> np.ndarray:
    """Bit-plane occupancy for boards of width ≤ 63 (one kernel call per board)."""
    nb, h, w = boards.shape
    out = np.zeros((nb, h, w, 8), dtype=np.int32)
    for i in range(nb):
        pl = to_planes(boards[i], _BITS)
        det = not pl[_SP].any()  # at p = 0 spawn candidates still draw (spec §2.2)
        out[i], _ = rollout(pl, w, float(thresh[i]), rngs[i], int(skip[i]), int(num_samples), det)
    return out


def advance_planes(
    board: np.ndarray, spawn_prob: float, rng: np.random.Generator, n: int
) -> np.ndarray:
    """``board`` advanced ``n`` generations on bit planes, modelled bits only (for tests)."""
    h, w = board.shape
    if w > MAX_WIDTH:
        raise ValueError(f"bit planes need W <= {MAX_WIDTH}, got {w}")
    thr = float(np.float32(spawn_prob))
    pl = to_planes(np.ascontiguousarray(board), _BITS)
    _, cur = rollout(pl, w, thr, rng, int(n), 0, False)
    return from_planes(cur, _BITS, w)


@numba.njit(cache=True, nogil=True)
def _count_board(board, counts):
    h, w = board.shape
    for y in range(h):
        for x in range(w):
            v = board[y, x]
            if v & c.ALIVE and not v & (c.AGENT | c.EXIT | c.FROZEN):
                counts[y, x, (v >> c.COLOR_SHIFT) & 7] += 1


def occupancy_slow(
    boards: np.ndarray,
    thresh: np.ndarray,
    rngs: Sequence[np.random.Generator],
    num_samples: int,
    skip: np.ndarray,
) -> np.ndarray:
    """Per-cell path through :func:`physics.advance` (any width; test oracle)."""
    nb, h, w = boards.shape
    out = np.zeros((nb, h, w, 8), dtype=np.int32)
    for i in range(nb):
        b = physics.advance(boards[i : i + 1], thresh[i], [rngs[i]], int(skip[i]))
        for _ in range(num_samples):
            b = physics.advance(b, thresh[i], [rngs[i]], 1)
            _count_board(b[0], out[i])
    return out
