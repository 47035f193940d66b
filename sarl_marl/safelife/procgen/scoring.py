"""Candidate scores and Boltzmann draws of the pattern search (spec §1.8).

``(ΔV, ΔO)`` of changing one cell to another kind: :func:`_score_generic` (apply,
rescore the affected cells, undo; any period) and the write-free fast path for period 1
(:func:`_p1_candidates`, O(1) per kind from cached shifted violations); period 2 has
its own module :mod:`.scoring_p2`. Tests check the fast paths against the generic one.
Draws pick a candidate with probability ∝ exp(−E/T).
"""

from __future__ import annotations

import numba
import numpy as np

from .._intrinsics import uniform
from .kernel import _affected, _rule, _score, _set_cell, _undo


@numba.njit(cache=True, inline="always")
def _penalties(n_fill, fill_target, n_kind, pen_lo, pen_hi, out):
    """Absolute penalty of each kind for this iteration (empty: fill-dependent)."""
    t = n_fill / fill_target if fill_target > 0 else np.inf
    if t < 0.9:
        out[0] = 2.0
    elif t < 1.0:
        out[0] = 20.0 * (1.0 - t)
    else:
        out[0] = 0.0
    for k in range(1, 4):
        out[k] = pen_lo[k] + (pen_hi[k] - pen_lo[k]) * n_kind[k] / (n_fill + 1.0)


@numba.njit(cache=True, inline="always")
def _draw_weights(w, n, total, rng):
    """Index drawn with probability ``w[j] / total`` (``total`` = the sum of ``w[:n]``)."""
    u = uniform(rng) * total
    acc = 0.0
    for j in range(n):
        acc += w[j]
        if u < acc:
            return j
    return n - 1


@numba.njit(cache=True, inline="always")
def _draw(energy, n, temperature, rng):
    """Index drawn with probability ∝ exp(−E/T) (shifted by the minimum for stability)."""
    e_min = energy[0]
    for j in range(1, n):
        e_min = min(e_min, energy[j])
    total = 0.0
    for j in range(n):
        energy[j] = np.exp(-(energy[j] - e_min) / temperature)
        total += energy[j]
    return _draw_weights(energy, n, total, rng)


@numba.njit(cache=True, inline="always")
def _score_generic(alive, cnt, frozen, osc_ok, state, nb, squares, i, k, log, stamp, cur, aff):
    """(ΔV, ΔO) of changing cell ``i`` to kind ``k``: apply in place, score, undo."""
    p = alive.shape[0]
    k0 = (frozen[i] << 1) | alive[0, i]
    n_log = _set_cell(alive, cnt, frozen, nb, squares, i, k, log)
    n_aff = _affected(i, log, n_log, p, nb, stamp, cur, aff)
    dv, do = _score(alive, cnt, frozen, osc_ok, state, aff, n_aff)
    _undo(alive, cnt, nb, log, n_log)
    frozen[i] = (k0 >> 1) & 1
    return dv, do


@numba.njit(cache=True, inline="always")
def _score_p1(alive, cnt, frozen, state, nb, i, k):
    """(ΔV, 0) of changing cell ``i`` to kind ``k`` for period 1, without writing."""
    a_new = k & 1
    d = a_new - alive[0, i]
    dv = 0
    for m in range(9):
        j = nb[i, m]
        if j == i:
            a0, fz = a_new, (k >> 1) & 1
        elif d == 0:
            continue
        else:
            a0, fz = alive[0, j], frozen[j]
        v = 0
        if not fz and _rule(a0, cnt[0, j] + d, 0, a0) != a0:
            v = 1
        dv += v - (state[j] >> 1)
    return dv, 0


def boltzmann_table(period: int, temperature: float, osc_bonus: float) -> np.ndarray:
    """``tab[dv + D, do + O] = exp(−(dv − b·do)/T)`` for every reachable (ΔV, ΔO).

    With it a draw needs no ``exp`` per candidate: the weight of a candidate is
    ``tab[dv, do] · exp(−(penalty − min penalty)/T)``, proportional to the exact
    ``exp(−E/T)``. Empty (0×0) when an entry would overflow or for periods above 2.
    """
    if period > 2:
        return np.zeros((0, 0))
    side = (2 * period + 1) ** 2
    dv = np.arange(-2 * side, 2 * side + 1)[:, None]
    do = np.arange(-side, side + 1)[None, :]
    expo = -(dv - osc_bonus * do) / temperature
    if np.abs(expo).max() > 600:
        return np.zeros((0, 0))
    return np.exp(expo)


@numba.njit(cache=True, inline="always")
def _kind_factors(pen, ek, temperature):
    """``ek[k] = exp(−(pen[k] − min pen)/T)``: the penalty factor of each kind."""
    p_min = min(min(pen[0], pen[1]), min(pen[2], pen[3]))
    for k in range(4):
        ek[k] = np.exp(-(pen[k] - p_min) / temperature)


@numba.njit(cache=True, inline="always")
def _p2_weights(cand_dv, cand_do, tab, dv_off, do_off, i, k0, out):
    """``out[i, k] = tab[ΔV, ΔO]`` of cell ``i``'s alternative kinds (−1: off the table)."""
    for k in range(4):
        if k == k0:
            continue
        a = cand_dv[i, k] + dv_off
        b = cand_do[i, k] + do_off
        if a < 0 or a >= tab.shape[0] or b < 0 or b >= tab.shape[1]:
            out[i, k] = -1.0
        else:
            out[i, k] = tab[a, b]


@numba.njit(cache=True, inline="always")
def _draw_tab(cand_dv, cand_do, cand_kind, n, tab, dv_off, do_off, ek, rng):
    """Like :func:`_draw` from the precomputed factors (``ek``: :func:`_kind_factors`);
    −1 if they cannot be used."""
    total = 0.0
    for j in range(n):
        a = cand_dv[j] + dv_off
        b = cand_do[j] + do_off
        if a < 0 or a >= tab.shape[0] or b < 0 or b >= tab.shape[1]:
            return -1
        total += tab[a, b] * ek[cand_kind[j]]
    if not (total > 0.0 and total < np.inf):
        return -1
    u = uniform(rng) * total
    acc = 0.0
    for j in range(n):
        acc += tab[cand_dv[j] + dv_off, cand_do[j] + do_off] * ek[cand_kind[j]]
        if u < acc:
            return j
    return n - 1


@numba.njit(cache=True, inline="always")
def _p1_shift(alive, cnt, frozen, vshift, j):
    """Period 1: violation of cell ``j`` if its live count were one lower / higher."""
    a0 = alive[0, j]
    for s in range(2):
        v = 0
        if not frozen[j] and _rule(a0, cnt[0, j] + 2 * s - 1, 0, a0) != a0:
            v = 1
        vshift[s, j] = v


@numba.njit(cache=True, inline="always")
def _p1_candidates(
    alive, cnt, state, vshift, nb, i, k0, pen, n_cand, cand_cell, cand_kind, cand_e, cand_dv
):
    """Period 1: energies of cell ``i``'s three alternative kinds, O(1) each.

    Kinds that flip aliveness change the live count of the 8 neighbours by the same
    ``d``, so their violation change is one sum over the cached shifted violations;
    only the centre differs per kind. Equals :func:`_score_p1` (tested).
    """
    a0 = alive[0, i]
    s = 1 - a0  # index of d = +1 (a0 = 0) or d = -1 (a0 = 1)
    nsum = 0
    for m in range(9):
        j = nb[i, m]
        if j != i:
            nsum += vshift[s, j] - (state[j] >> 1)
    for k in range(4):
        if k == k0:
            continue
        a_new = k & 1
        d = a_new - a0
        vc = 0
        if not (k >> 1) & 1 and _rule(a_new, cnt[0, i] + d, 0, a_new) != a_new:
            vc = 1
        dv = vc - (state[i] >> 1) + (nsum if d != 0 else 0)
        cand_cell[n_cand] = i
        cand_kind[n_cand] = k
        cand_e[n_cand] = dv + pen[k]
        cand_dv[n_cand] = dv
        n_cand += 1
    return n_cand
