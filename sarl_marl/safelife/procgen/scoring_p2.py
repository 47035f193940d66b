"""Period-2 candidate scores of the pattern search (spec §1.8), table driven.

For period 2 a cell's state (violations × 2 + oscillates, :func:`.kernel._cell_state`)
is a function of its *code* ``alive0 | frozen << 1 | alive1 << 2 | osc_ok << 3`` and its
layer-1 live count; its layer-1 value is a function of ``alive0 | frozen << 1`` and its
layer-0 count. The search keeps one *key* per cell (:func:`_key`) holding both pairs,
and :func:`p2_tables` maps them to the packed state ``violations · 256 + oscillates``
and to the next aliveness. Changes of (ΔV, ΔO) add up as one packed integer
(``|ΔO| ≤ 25 < 128``), unpacked by :func:`_unpack`.

:func:`_score_p2_cell` scores all three alternative kinds of one cell on its 5×5 patch
in one pass, writing nothing but its outputs and scratch. The search caches the scores
per cell and drops them with :func:`_invalidate_p2` when something they read changes.
Tests check the scores against the generic apply-score-undo scorer.
"""

from __future__ import annotations

import numba
import numpy as np

from .kernel import _rule

#: packing factor of (ΔV, ΔO) sums
PACK = 256
#: key bit of the layer-1 aliveness (code bit 2 of the low byte)
L1_BIT = 64


@numba.njit(cache=True)
def p2_tables():
    """(R, T): ``R[(alive | frozen << 1) << 4 | count0]`` the next aliveness under the
    search rule; ``T[code << 4 | count1]`` the packed state (0 for frozen cells)."""
    rule = np.zeros(64, np.int64)
    tab = np.zeros(256, np.int64)
    for c0 in range(4):
        a, fz = c0 & 1, c0 >> 1
        for m in range(16):
            rule[c0 << 4 | m] = _rule(a, m, fz, a)
    for code in range(16):
        a0, fz, l1, ok = code & 1, (code >> 1) & 1, (code >> 2) & 1, code >> 3
        for m in range(16):
            if fz:
                continue
            osc = 1 if l1 != a0 else 0
            v = 1 if _rule(l1, m, 0, a0) != a0 else 0
            if osc and not ok:
                v += 1
            tab[code << 4 | m] = PACK * v + osc
    return rule, tab


@numba.njit(cache=True, inline="always")
def _key(alive, cnt, frozen, osc_ok, j):
    """``(code << 4 | count1) | ((code & 3) << 4 | count0) << 8`` of cell ``j``."""
    c0 = alive[0, j] | (frozen[j] << 1)
    code = c0 | (alive[1, j] << 2) | (osc_ok[j] << 3)
    return (np.int64(code) << 4 | cnt[1, j]) | (np.int64(c0) << 4 | cnt[0, j]) << 8


@numba.njit(cache=True, inline="always")
def _unpack(tot):
    dv = (tot + PACK // 2) // PACK
    return dv, tot - PACK * dv


#: the eight inner neighbours of the 5×5 patch (flat q = 5 r + s), its outer ring, and
#: the offsets of a 3×3 block in patch coordinates
_INNER = np.array([6, 7, 8, 11, 13, 16, 17, 18], np.int64)
_RING = np.array([0, 1, 2, 3, 4, 5, 9, 10, 14, 15, 19, 20, 21, 22, 23, 24], np.int64)
_BLOCK = np.array([-6, -5, -4, -1, 0, 1, 4, 5, 6], np.int64)


@numba.njit(cache=True, inline="always")
def _score_p2_cell(key, rule, tab, sq2, x, out_dv, out_do, w, dl, dcb):
    """(ΔV, ΔO) of the three alternative kinds of cell ``x`` into ``out_*[x, kind]``.

    ``w`` (25,) scratch: keys of the inner 3×3 of the 5×5 patch (flat offsets
    ``sq2[x]``, centre 12); ``dl`` (≥ 8,) scratch: the layer-1 change of each inner
    neighbour; ``dcb`` (≥ 25,) scratch: the layer-1 count change at each patch cell. The
    two kinds that flip aliveness change the neighbours' layer 1 by the same ``dl`` and
    the patch's layer-1 counts by its 3×3 box sums ``dcb`` (scattered from the few
    neighbours that move); the outer ring (out of the centre's reach) is scored once for
    both, the inner 3×3 per kind. The kind that keeps aliveness changes only the
    centre's layer 1. Needs boards of at least 5×5.
    """
    for t in range(8):
        q = _INNER[t]
        w[q] = key[sq2[x, q]]
    kx = key[sq2[x, 12]]
    k1x = kx & 255
    cx, c1x, c0x = k1x >> 4, k1x & 15, (kx >> 8) & 15
    a0x, fzx, a1x, okx = cx & 1, (cx >> 1) & 1, (cx >> 2) & 1, cx >> 3
    psx = tab[k1x]
    # kind keeping aliveness, frozen flag flipped
    f = 1 - fzx
    l1c = rule[(a0x | (f << 1)) << 4 | c0x]
    dcen = l1c - a1x
    tot = tab[(a0x | (f << 1) | (l1c << 2) | (okx << 3)) << 4 | (c1x + dcen)] - psx
    if dcen != 0:
        for t in range(8):
            kq = w[_INNER[t]] & 255
            tot += tab[kq + dcen] - tab[kq]
    k = a0x | (f << 1)
    out_dv[x, k], out_do[x, k] = _unpack(tot)
    # kinds flipping aliveness: shared layer-1 changes of the eight neighbours
    an = 1 - a0x
    d = an - a0x
    for q in range(25):
        dcb[q] = 0
    moved = 0
    for t in range(8):
        kq = w[_INNER[t]]
        e = rule[(kq >> 8) + d] - ((kq >> 6) & 1)
        dl[t] = e
        moved |= e
    ring = 0
    if moved:  # branch-free from here: which neighbours move is unpredictable
        for t in range(8):
            for m in range(9):
                dcb[_INNER[t] + _BLOCK[m]] += dl[t]
        for t in range(16):
            q = _RING[t]
            kq = key[sq2[x, q]] & 255
            ring += tab[kq + dcb[q]] - tab[kq]
    for f in range(2):
        l1c = rule[(an | (f << 1)) << 4 | (c0x + d)]
        dcen = l1c - a1x
        centre = (an | (f << 1) | (l1c << 2) | (okx << 3)) << 4 | c1x
        tot = ring + tab[centre + dcb[12] + dcen] - psx
        if moved or dcen != 0:
            for t in range(8):
                q = _INNER[t]
                kq = w[q] & 255
                tot += tab[kq + L1_BIT * dl[t] + dcb[q] + dcen] - tab[kq]
        k = an | (f << 1)
        out_dv[x, k], out_do[x, k] = _unpack(tot)


@numba.njit(cache=True, inline="always")
def _invalidate_p2(valid, sq2, sq3, i, log, n_log):
    """Drop the cached scores that a change at ``i`` (undo log ``log``) can alter.

    The scores of cell ``x`` read layer 0 within radius 2 of ``x`` (the layer-0 counts
    of its 3×3) and layer 1 with its counts within radius 2: so a layer-0 change at
    ``i`` reaches the cells within radius 2 of it, a layer-1 change (which moves the
    counts of its own 3×3) those within radius 3.
    """
    for m in range(sq2.shape[1]):
        valid[sq2[i, m]] = 0
    for k in range(n_log):
        if log[k, 0] == 1:
            c = log[k, 1]
            for m in range(sq3.shape[1]):
                valid[sq3[c, m]] = 0
