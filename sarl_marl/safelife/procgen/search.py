"""The numba kernel of the pattern search (spec §1.8); see :mod:`.patterns`.

Each iteration picks a focus cell (a violating VIOL cell, else an unused seed, else any
NEW cell), scores every NEW cell of the ``(2p+1)²`` square around it changed to each
of its three other kinds (:mod:`.scoring`; period 2: :mod:`.scoring_p2`), draws one with
probability ∝ exp(−E/T), ``E = ΔV − b·ΔO + penalty``, and applies it to the incremental
state (:mod:`.kernel`). For period 2 the (ΔV, ΔO) and Boltzmann weights of every cell's
kinds are cached and dropped only where an applied change can alter them, so the
candidates and draws are exactly those of rescoring everything each iteration.
"""

from __future__ import annotations

import numba
import numpy as np

from .._intrinsics import uniform
from .kernel import (
    MAX_ITER,
    NEW,
    OSC,
    SUCCESS,
    VIOL,
    _affected,
    _cell_state,
    _init_layers,
    _set_add,
    _set_cell,
    _set_remove,
    square_table,
)  # fmt: skip
from .scoring import (
    _draw,
    _draw_tab,
    _draw_weights,
    _kind_factors,
    _p1_candidates,
    _p1_shift,
    _p2_weights,
    _penalties,
    _score_generic,
    boltzmann_table,
)  # fmt: skip
from .scoring_p2 import _invalidate_p2, _key, _score_p2_cell, p2_tables

__all__ = ["MAX_ITER", "NEW", "OSC", "SUCCESS", "VIOL", "boltzmann_table", "search", "square_table"]


@numba.njit(cache=True)
def search(kinds, mask, seeds, period, max_iter, min_fill, temperature, osc_bonus, pen_lo, pen_hi,
           nb, squares, tab, rng):  # fmt: skip
    """Run the pattern search in place on flat ``kinds`` (H·W,) int8; returns
    (status, iterations).

    ``kinds`` holds ``alive | frozen << 1`` per cell; ``mask`` the NEW / OSC / VIOL bits;
    ``seeds`` flat cell indices (each used at most once as a focus); ``pen_lo`` /
    ``pen_hi`` the (0 %, 100 %) penalty pairs indexed by kind (entry 0 unused); ``nb``
    the 3×3 neighbour table and ``squares[r - 1]`` the radius-r square tables
    (:func:`square_table`, r = 1..p + 1: period 2 drops cached scores within radius 3);
    ``tab`` the Boltzmann factors of :func:`boltzmann_table` (empty: compute ``exp`` per
    candidate); ``rng`` the ``[fn, state]`` handle of a Generator
    (``streams.bitgen_handle``). ``status`` is SUCCESS or MAX_ITER.
    """
    n = kinds.shape[0]
    p = period
    n_log_max = 1
    for t in range(1, p):
        n_log_max += (2 * t + 1) ** 2
    log = np.empty((n_log_max, 2), np.int64)
    aff = np.empty(9 * n_log_max + 1, np.int64)
    stamp = np.zeros(n, np.int64)
    frozen, alive, cnt = _init_layers(kinds, p, nb, log)
    osc_ok = np.empty(n, np.uint8)
    state = np.empty(n, np.int64)
    bad = np.empty(n, np.int64)
    bad_pos = -np.ones(n, np.int64)
    n_bad = 0
    placeable = np.empty(n, np.int64)
    n_place = 0
    n_kind = np.zeros(4, np.int64)
    for i in range(n):
        osc_ok[i] = 1 if mask[i] & OSC else 0
    for i in range(n):
        state[i] = _cell_state(alive, cnt, frozen, osc_ok, i)
        if mask[i] & NEW:
            placeable[n_place] = i
            n_place += 1
            n_kind[kinds[i]] += 1
        if mask[i] & VIOL and state[i] >= 2:
            n_bad = _set_add(bad, bad_pos, n_bad, i)
    seed_items = np.empty(n, np.int64)
    seed_pos = -np.ones(n, np.int64)
    n_seed = 0
    for i in seeds:
        n_seed = _set_add(seed_items, seed_pos, n_seed, i)
    area = n_place
    fill_target = min_fill * area
    limit = int(max_iter * area * p)
    pen = np.empty(4)
    around = squares[p - 1]
    n_cand_max = around.shape[1] * 3
    cand_cell = np.empty(n_cand_max, np.int64)
    cand_kind = np.empty(n_cand_max, np.int64)
    cand_e = np.empty(n_cand_max)
    cand_dv = np.zeros(n_cand_max, np.int64)
    cand_do = np.zeros(n_cand_max, np.int64)
    ek = np.empty(4)
    pen_prev = np.full(4, np.nan)  # penalties ek was computed for
    use_tab = tab.shape[0] > 0
    dv_off = (tab.shape[0] - 1) // 2
    do_off = (tab.shape[1] - 1) // 2
    vshift = np.zeros((2, n), np.int64)
    if p == 1:
        for i in range(n):
            _p1_shift(alive, cnt, frozen, vshift, i)
    # period 2: cached (ΔV, ΔO) per cell and kind, valid while nothing they read changed
    cache_dv = np.zeros((n, 4), np.int64)
    cache_do = np.zeros((n, 4), np.int64)
    cache_w = np.zeros((n, 4))
    cand_w = np.empty(n_cand_max)
    valid = np.zeros(n, np.uint8)
    key = np.zeros(n, np.int64)
    if p == 2:
        for i in range(n):
            key[i] = _key(alive, cnt, frozen, osc_ok, i)
    rule, tab2 = p2_tables()
    sq_inv = squares[p]
    w = np.zeros(25, np.int64)
    dl = np.zeros(49, np.int64)
    dcb = np.zeros(35, np.int64)
    return _iterate(
        kinds, mask, p, limit, temperature, osc_bonus, pen_lo, pen_hi, nb, squares, tab, rng,
        log, aff, stamp, frozen, alive, cnt, osc_ok, state, bad, bad_pos, n_bad, placeable, n_place,
        n_kind, seed_items, seed_pos, n_seed, area, fill_target, pen, around, cand_cell, cand_kind,
        cand_e, cand_dv, cand_do, ek, pen_prev, use_tab, dv_off, do_off, vshift, cache_dv, cache_do,
        cache_w, cand_w, valid, key, rule, tab2, sq_inv, w, dl, dcb,
    )  # fmt: skip


@numba.njit(cache=True, _nrt=False)
def _iterate(
    kinds, mask, p, limit, temperature, osc_bonus, pen_lo, pen_hi, nb, squares, tab, rng,
    log, aff, stamp, frozen, alive, cnt, osc_ok, state, bad, bad_pos, n_bad, placeable, n_place,
    n_kind, seed_items, seed_pos, n_seed, area, fill_target, pen, around, cand_cell, cand_kind,
    cand_e, cand_dv, cand_do, ek, pen_prev, use_tab, dv_off, do_off, vshift, cache_dv, cache_do,
    cache_w, cand_w, valid, key, rule, tab2, sq_inv, w, dl, dcb,
):  # fmt: skip
    """The iterations of :func:`search` (its state allocated there).

    Compiled without numba's reference counting: it allocates nothing, and the counts
    that passing arrays into the inlined helpers would add (atomic increments and
    decrements, more than half the run time) buy nothing here.
    """
    cur = 0
    for it in range(limit):
        n_fill = area - n_kind[0]
        if n_bad == 0 and n_fill >= fill_target:
            return SUCCESS, it
        if n_bad > 0:
            focus = bad[int(uniform(rng) * n_bad)]
        elif n_seed > 0:
            focus = seed_items[int(uniform(rng) * n_seed)]
        else:
            focus = placeable[int(uniform(rng) * n_place)]
        n_seed = _set_remove(seed_items, seed_pos, n_seed, focus)
        _penalties(n_fill, fill_target, n_kind, pen_lo, pen_hi, pen)
        n_cand = 0
        if use_tab and (pen[0] != pen_prev[0] or pen[1] != pen_prev[1] or pen[2] != pen_prev[2]
                        or pen[3] != pen_prev[3]):  # fmt: skip
            _kind_factors(pen, ek, temperature)  # exp only when a penalty moved
            for k in range(4):
                pen_prev[k] = pen[k]
        tab_ok = use_tab
        total = 0.0
        for m in range(around.shape[1]):
            i = around[focus, m]
            if not mask[i] & NEW:
                continue
            k0 = kinds[i]
            if p == 1:
                n_cand = _p1_candidates(alive, cnt, state, vshift, nb, i, k0, pen, n_cand,
                                        cand_cell, cand_kind, cand_e, cand_dv)  # fmt: skip
                continue
            if p == 2:
                if not valid[i]:
                    _score_p2_cell(key, rule, tab2, around, i, cache_dv, cache_do, w, dl, dcb)
                    _p2_weights(cache_dv, cache_do, tab, dv_off, do_off, i, k0, cache_w)
                    valid[i] = 1
                for k in range(4):
                    if k != k0:
                        wk = cache_w[i, k] * ek[k]
                        if cache_w[i, k] < 0:
                            tab_ok = False
                        total += wk
                        cand_w[n_cand] = wk
                        cand_cell[n_cand] = i
                        cand_kind[n_cand] = k
                        n_cand += 1
                continue
            for k in range(4):
                if k == k0:
                    continue
                cur += 1
                dv, do = _score_generic(
                    alive, cnt, frozen, osc_ok, state, nb, squares, i, k, log, stamp, cur, aff
                )
                cand_cell[n_cand] = i
                cand_kind[n_cand] = k
                cand_e[n_cand] = dv - osc_bonus * do + pen[k]
                cand_dv[n_cand] = dv
                cand_do[n_cand] = do
                n_cand += 1
        if n_cand == 0:
            continue
        j = -1
        if p == 2:
            if tab_ok and total > 0.0 and total < np.inf:
                j = _draw_weights(cand_w, n_cand, total, rng)
        elif use_tab:
            j = _draw_tab(cand_dv, cand_do, cand_kind, n_cand, tab, dv_off, do_off, ek, rng)
        if j < 0:
            if p == 2:  # energies only for this fallback
                for c in range(n_cand):
                    i, k = cand_cell[c], cand_kind[c]
                    cand_e[c] = cache_dv[i, k] - osc_bonus * cache_do[i, k] + pen[k]
            j = _draw(cand_e, n_cand, temperature, rng)
        i = cand_cell[j]
        n_kind[kinds[i]] -= 1
        kinds[i] = cand_kind[j]
        n_kind[cand_kind[j]] += 1
        n_log = _set_cell(alive, cnt, frozen, nb, squares, i, cand_kind[j], log)
        cur += 1
        n_aff = _affected(i, log, n_log, p, nb, stamp, cur, aff)
        if p == 2:
            _invalidate_p2(valid, around, sq_inv, i, log, n_log)
            for m in range(9):  # layer-0 counts (only the 3×3 of i moves)
                key[nb[i, m]] = _key(alive, cnt, frozen, osc_ok, nb[i, m])
        for m in range(n_aff):
            a = aff[m]
            state[a] = _cell_state(alive, cnt, frozen, osc_ok, a)
            if p == 1:
                _p1_shift(alive, cnt, frozen, vshift, a)
            elif p == 2:
                key[a] = _key(alive, cnt, frozen, osc_ok, a)

            if mask[a] & VIOL and state[a] >= 2:
                n_bad = _set_add(bad, bad_pos, n_bad, a)
            else:
                n_bad = _set_remove(bad, bad_pos, n_bad, a)
    return MAX_ITER, limit
