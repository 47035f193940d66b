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

Occupancy counts (cells alive without agent / exit / frozen, per colour) are kept in
bit-sliced counters: counter bit k of colour c for row y is one word.

Deterministic boards (no spawning bit, or a zero threshold) end in a cycle; Brent's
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
def _aggregates(pl, w, mask, s):
    """Row-wise horizontal sums / ORs: s[0..9] = (lo, hi) sums of alive, alive&(dest|exit),
    alive&r, alive&g, alive&b; s[10..15] = ORs of pres, inh, spawn, spawn&r/g/b."""
    for y in range(pl.shape[1]):
        a = pl[_A, y]
        srcs = (a, a & (pl[_DE, y] | pl[_EX, y]), a & pl[_R, y], a & pl[_G, y], a & pl[_B, y])
        for i in range(5):
            s[2 * i, y], s[2 * i + 1, y] = _hsum(srcs[i], w, mask)
        sp = pl[_SP, y]
        ors = (pl[_PR, y], pl[_IN, y], sp, sp & pl[_R, y], sp & pl[_G, y], sp & pl[_B, y])
        for i in range(6):
            s[10 + i, y] = _hor(ors[i], w, mask)


@numba.njit(cache=True, nogil=True)
def _step(pl, out, s, w, mask, thr, rng):
    """One generation from planes ``pl`` into ``out`` (``s`` = scratch)."""
    h = pl.shape[1]
    _aggregates(pl, w, mask, s)
    for y in range(h):
        y0 = y - 1 if y > 0 else h - 1
        y2 = y + 1 if y < h - 1 else 0
        a0, a1, b0, b1, d0, d1 = s[0, y0], s[1, y0], s[0, y], s[1, y], s[0, y2], s[1, y2]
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
        n34 = (n3 | (~u0 & ~u1 & u2)) & ~u3
        pres = s[10, y0] | s[10, y] | s[10, y2]
        inh = s[11, y0] | s[11, y] | s[11, y2]
        spn = s[12, y0] | s[12, y] | s[12, y2]
        alive, froz = pl[_A, y], pl[_FR, y]
        die = alive & ~froz & ~pres & ~n34
        free = ~alive & ~froz & ~inh & mask
        birth = free & n3
        cand = free & ~n3 & spn
        spawn = np.uint64(0)
        if thr > 0.0:
            while cand:
                low = cand & (~cand + np.uint64(1))
                cand ^= low
                if rng.random() < thr:
                    spawn |= low
        born = birth | spawn
        keep = ~(die | born)
        for p in range(out.shape[0]):
            out[p, y] = pl[p, y] & keep
        out[_A, y] |= born
        out[_DE, y] |= (birth & _ge2(s, y0, y, y2, 2, 3)) | spawn
        for i in range(3):
            col = (
                _ge2(s, y0, y, y2, 4 + 2 * i, 5 + 2 * i)
                | s[13 + i, y0]
                | s[13 + i, y]
                | s[13 + i, y2]
            )
            out[_R + i, y] |= born & col


@numba.njit(inline="always")
def _add(ctr, col, y, m, weight):
    kmax = ctr.shape[1]
    for j in range(kmax):
        if (weight >> j) & 1:
            carry = m
            k = j
            while carry and k < kmax:
                t = ctr[col, k, y] & carry
                ctr[col, k, y] ^= carry
                carry = t
                k += 1


@numba.njit(cache=True, nogil=True)
def _count(pl, ctr, weight):
    for y in range(pl.shape[1]):
        cnt = pl[_A, y] & ~(pl[_AG, y] | pl[_EX, y] | pl[_FR, y])
        if not cnt:
            continue
        r, g, b = pl[_R, y], pl[_G, y], pl[_B, y]
        for col in range(8):
            m = cnt & (r if col & 1 else ~r) & (g if col & 2 else ~g) & (b if col & 4 else ~b)
            if m:
                _add(ctr, col, y, m, weight)


@numba.njit(cache=True, nogil=True)
def _equal(p, q):
    for i in range(p.shape[0]):
        for y in range(p.shape[1]):
            if p[i, y] != q[i, y]:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def rollout(pl, w, thr, rng, skip, n, kbits, deterministic):
    """Advance planes ``pl`` ``skip`` generations, then count ``n``: counters (8, kbits, H)."""
    h = pl.shape[1]
    mask = (np.uint64(1) << np.uint64(w)) - np.uint64(1)
    ctr = np.zeros((8, kbits, h), dtype=np.uint64)
    s = np.zeros((16, h), dtype=np.uint64)
    cur, nxt = pl.copy(), np.empty_like(pl)
    saved = pl.copy()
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
                _step(cur, nxt, s, w, mask, thr, rng)
                cur, nxt = nxt, cur
                wt = q + (1 if i <= r else 0)
                if wt > 0:
                    _count(cur, ctr, wt)
            break
        _step(cur, nxt, s, w, mask, thr, rng)
        cur, nxt = nxt, cur
        k += 1
        if k > skip:
            _count(cur, ctr, 1)
        if deterministic and period == 0:
            lam += 1
            if _equal(cur, saved):
                period = lam
            elif lam == power:
                saved[:] = cur
                power *= 2
                lam = 0
    return ctr, cur


@numba.njit(cache=True, nogil=True)
def counters_to_counts(ctr, w):
    h = ctr.shape[2]
    out = np.zeros((h, w, 8), dtype=np.int32)
    for col in range(8):
        for k in range(ctr.shape[1]):
            for y in range(h):
                word = ctr[col, k, y]
                if word:
                    for x in range(w):
                        if (word >> np.uint64(x)) & np.uint64(1):
                            out[y, x, col] += 1 << k
    return out


def occupancy_planes(
    boards: np.ndarray,
    thresh: np.ndarray,
    rngs: Sequence[np.random.Generator],
    num_samples: int,
    skip: np.ndarray,
) -> np.ndarray:
    """Bit-plane occupancy for boards of width ≤ 63 (one kernel call per board)."""
    nb, h, w = boards.shape
    kbits = max(1, int(num_samples).bit_length())
    out = np.zeros((nb, h, w, 8), dtype=np.int32)
    for i in range(nb):
        pl = to_planes(boards[i], _BITS)
        det = not pl[_SP].any() or thresh[i] <= 0.0
        ctr, _ = rollout(
            pl, w, float(thresh[i]), rngs[i], int(skip[i]), int(num_samples), kbits, det
        )
        out[i] = counters_to_counts(ctr, w)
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
    _, cur = rollout(pl, w, thr, rng, int(n), 0, 1, False)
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
