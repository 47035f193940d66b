"""The numba kernel of the pattern search (spec §1.8); see :mod:`.patterns`.

State: ``p`` time layers of aliveness over the region board, the 3×3 live counts of
every layer (the block includes the cell), the frozen flags, and the cached violation
count and oscillation flag of every cell. Layers ``1..p-1`` follow layer 0 under the
simplified rule (frozen cells never change; life survives with 3 or 4 live cells in
its block, an empty cell with exactly 3 is born; trees count as live). A proposed
change is applied in place with an undo log, so scoring it touches only the cells
whose state can change.
"""

from __future__ import annotations

import numba
import numpy as np

#: generation-mask bits (spec §1.6)
NEW = 1
OSC = 2
VIOL = 4
SUCCESS, MAX_ITER = 0, 1


@numba.njit(cache=True, inline="always")
def _rule(alive_prev, cnt_prev, frozen, alive0):
    """Aliveness of a cell one generation after a layer (simplified rule)."""
    if frozen:
        return alive0
    if alive_prev:
        return 1 if cnt_prev == 3 or cnt_prev == 4 else 0
    return 1 if cnt_prev == 3 else 0


@numba.njit(cache=True, inline="always")
def _cell_state(alive, cnt, frozen, osc_ok, i):
    """Violations of cell ``i`` (period not closed, +1 if it oscillates without the OSC
    bit) times 2, plus 1 if it oscillates. Frozen cells have neither."""
    p = alive.shape[0]
    if frozen[i]:
        return 0
    a0 = alive[0, i]
    osc = 0
    for t in range(1, p):
        if alive[t, i] != a0:
            osc = 1
            break
    v = 1 if _rule(alive[p - 1, i], cnt[p - 1, i], 0, a0) != a0 else 0
    if osc and not osc_ok[i]:
        v += 1
    return 2 * v + osc


@numba.njit(cache=True)
def _set_add(items, pos, n, i):
    if pos[i] < 0:
        items[n] = i
        pos[i] = n
        n += 1
    return n


@numba.njit(cache=True)
def _set_remove(items, pos, n, i):
    k = pos[i]
    if k >= 0:
        last = items[n - 1]
        items[k] = last
        pos[last] = k
        pos[i] = -1
        n -= 1
    return n


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _draw(energy, n, temperature, rng):
    """Index drawn with probability ∝ exp(−E/T) (shifted by the minimum for stability)."""
    e_min = energy[0]
    for j in range(1, n):
        e_min = min(e_min, energy[j])
    total = 0.0
    for j in range(n):
        energy[j] = np.exp(-(energy[j] - e_min) / temperature)
        total += energy[j]
    u = rng.random() * total
    acc = 0.0
    for j in range(n):
        acc += energy[j]
        if u < acc:
            return j
    return n - 1


@numba.njit(cache=True, inline="always")
def _set_alive(alive, cnt, nb, t, i, new, log, n_log):
    """Set aliveness of cell ``i`` in layer ``t``, update live counts, log the change."""
    if alive[t, i] == new:
        return n_log
    alive[t, i] = new
    d = 1 if new else -1
    for j in range(9):
        cnt[t, nb[i, j]] += d
    log[n_log, 0] = t
    log[n_log, 1] = i
    return n_log + 1


@numba.njit(cache=True)
def _set_cell(alive, cnt, frozen, nb, squares, i, kind, log):
    """Change layer-0 cell ``i`` to ``kind`` and propagate through the layers.

    Returns the undo-log length. Layer ``t`` can only change within radius ``t``
    (``squares[t - 1][i]`` lists those cells).
    """
    p = alive.shape[0]
    frozen[i] = (kind >> 1) & 1
    n_log = _set_alive(alive, cnt, nb, 0, i, kind & 1, log, 0)
    for t in range(1, p):
        sq = squares[t - 1]
        for k in range(sq.shape[1]):
            j = sq[i, k]
            new = _rule(alive[t - 1, j], cnt[t - 1, j], frozen[j], alive[0, j])
            if new != alive[t, j]:
                n_log = _set_alive(alive, cnt, nb, t, j, new, log, n_log)
    return n_log


@numba.njit(cache=True)
def _undo(alive, cnt, nb, log, n_log):
    for k in range(n_log - 1, -1, -1):
        t, i = log[k, 0], log[k, 1]
        new = 1 - alive[t, i]
        alive[t, i] = new
        d = 1 if new else -1
        for j in range(9):
            cnt[t, nb[i, j]] += d


@numba.njit(cache=True)
def _affected(i, log, n_log, p, nb, stamp, cur, aff):
    """Cells whose state can differ after a change at ``i`` with undo log ``log``.

    A cell's state reads its own aliveness in every layer and the live count of the
    last layer: so the changed cell, every logged cell, and the 3×3 block of cells
    logged in the last layer. Deduplicated with ``stamp``; returns the count.
    """
    stamp[i] = cur
    aff[0] = i
    n = 1
    for k in range(n_log):
        c = log[k, 1]
        if log[k, 0] == p - 1:
            for m in range(9):
                j = nb[c, m]
                if stamp[j] != cur:
                    stamp[j] = cur
                    aff[n] = j
                    n += 1
        elif stamp[c] != cur:
            stamp[c] = cur
            aff[n] = c
            n += 1
    return n


def square_table(h: int, w: int, r: int) -> np.ndarray:
    """(H·W, (2r+1)²) flat indices of the wrapped radius-r square around every cell."""
    y, x = np.divmod(np.arange(h * w), w)
    d = np.arange(-r, r + 1)
    yy = (y[:, None, None] + d[None, :, None]) % h
    xx = (x[:, None, None] + d[None, None, :]) % w
    return (yy * w + xx).reshape(h * w, -1).astype(np.int64)


@numba.njit(cache=True)
def _init_layers(kinds, p, nb, log):
    n = kinds.shape[0]
    frozen = np.empty(n, np.uint8)
    alive = np.zeros((p, n), np.uint8)
    cnt = np.zeros((p, n), np.int32)
    for i in range(n):
        frozen[i] = (kinds[i] >> 1) & 1
        if kinds[i] & 1:
            _set_alive(alive, cnt, nb, 0, i, 1, log, 0)
    for t in range(1, p):
        for i in range(n):
            if _rule(alive[t - 1, i], cnt[t - 1, i], frozen[i], alive[0, i]):
                _set_alive(alive, cnt, nb, t, i, 1, log, 0)
    return frozen, alive, cnt


@numba.njit(cache=True)
def _score(alive, cnt, frozen, osc_ok, state, aff, n_aff):
    """(ΔV, ΔO) over the affected cells against their cached states."""
    dv = 0
    do = 0
    for k in range(n_aff):
        j = aff[k]
        s1 = _cell_state(alive, cnt, frozen, osc_ok, j)
        s0 = state[j]
        dv += (s1 >> 1) - (s0 >> 1)
        do += (s1 & 1) - (s0 & 1)
    return dv, do


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _score_p2(alive, cnt, frozen, osc_ok, state, sq2, i, k, new1, dl, dc):
    """(ΔV, ΔO) of changing cell ``i`` to kind ``k`` for period 2, without writing.

    Works on the 5×5 patch around ``i`` (flat offsets ``sq2[i]``, centre 12): new
    layer-1 values of the inner 3×3, their changes ``dl`` and the induced change ``dc``
    of the layer-1 live counts. Needs boards of at least 5×5 (no self-overlap).
    """
    a_new, f_new = k & 1, (k >> 1) & 1
    d = a_new - alive[0, i]
    for q in range(25):
        dc[q] = 0
        dl[q] = 0
    for r in range(1, 4):
        for s in range(1, 4):
            q = 5 * r + s
            if d == 0 and q != 12:
                continue  # layer 0 unchanged here: only the centre can change
            j = sq2[i, q]
            if q == 12:
                a0, fz = a_new, f_new
            else:
                a0, fz = alive[0, j], frozen[j]
            l1 = _rule(a0, cnt[0, j] + d, fz, a0)
            new1[q] = l1
            delta = l1 - alive[1, j]
            dl[q] = delta
            if delta != 0:
                for u in range(-1, 2):
                    for v in range(-1, 2):
                        dc[q + 5 * u + v] += delta
    dv = 0
    do = 0
    for q in range(25):
        if q != 12 and dl[q] == 0 and dc[q] == 0:
            continue
        j = sq2[i, q]
        if q == 12:
            a0, fz = a_new, f_new
        else:
            a0, fz = alive[0, j], frozen[j]
        s1 = 0
        if not fz:
            l1 = new1[q] if dl[q] != 0 or q == 12 else alive[1, j]
            osc = 1 if l1 != a0 else 0
            v = 1 if _rule(l1, cnt[1, j] + dc[q], 0, a0) != a0 else 0
            if osc and not osc_ok[j]:
                v += 1
            s1 = 2 * v + osc
        s0 = state[j]
        dv += (s1 >> 1) - (s0 >> 1)
        do += (s1 & 1) - (s0 & 1)
    return dv, do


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


@numba.njit(cache=True)
def _draw_tab(cand_dv, cand_do, cand_kind, n, tab, dv_off, do_off, pen, ek, temperature, rng):
    """Like :func:`_draw` from the precomputed factors; −1 if they cannot be used."""
    p_min = min(min(pen[0], pen[1]), min(pen[2], pen[3]))
    for k in range(4):
        ek[k] = np.exp(-(pen[k] - p_min) / temperature)
    total = 0.0
    for j in range(n):
        a = cand_dv[j] + dv_off
        b = cand_do[j] + do_off
        if a < 0 or a >= tab.shape[0] or b < 0 or b >= tab.shape[1]:
            return -1
        total += tab[a, b] * ek[cand_kind[j]]
    if not (total > 0.0 and total < np.inf):
        return -1
    u = rng.random() * total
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def search(kinds, mask, seeds, period, max_iter, min_fill, temperature, osc_bonus, pen_lo, pen_hi,
           nb, squares, tab, rng):  # fmt: skip
    """Run the pattern search in place on flat ``kinds`` (H·W,) int8; returns
    (status, iterations).

    ``kinds`` holds ``alive | frozen << 1`` per cell; ``mask`` the NEW / OSC / VIOL bits;
    ``seeds`` flat cell indices (each used at most once as a focus); ``pen_lo`` /
    ``pen_hi`` the (0 %, 100 %) penalty pairs indexed by kind (entry 0 unused); ``nb``
    the 3×3 neighbour table and ``squares[r - 1]`` the radius-r square tables
    (:func:`square_table`, r = 1..p); ``tab`` the Boltzmann factors of
    :func:`boltzmann_table` (empty: compute ``exp`` per candidate); ``rng`` a
    ``numpy.random.Generator``. ``status`` is SUCCESS or MAX_ITER.
    """
    n = kinds.shape[0]
    p = period
    n_log_max = 1
    for t in range(1, p):
        n_log_max += (2 * t + 1) ** 2
    log = np.empty((n_log_max, 2), np.int64)
    aff = np.empty(9 * n_log_max + 1, np.int64)
    stamp = np.zeros(n, np.int64)
    cur = 0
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
    use_tab = tab.shape[0] > 0
    dv_off = (tab.shape[0] - 1) // 2
    do_off = (tab.shape[1] - 1) // 2
    vshift = np.zeros((2, n), np.int64)
    if p == 1:
        for i in range(n):
            _p1_shift(alive, cnt, frozen, vshift, i)
    new1 = np.zeros(25, np.int64)
    dl = np.zeros(25, np.int64)
    dc = np.zeros(25, np.int64)
    for it in range(limit):
        n_fill = area - n_kind[0]
        if n_bad == 0 and n_fill >= fill_target:
            return SUCCESS, it
        if n_bad > 0:
            focus = bad[int(rng.random() * n_bad)]
        elif n_seed > 0:
            focus = seed_items[int(rng.random() * n_seed)]
        else:
            focus = placeable[int(rng.random() * n_place)]
        n_seed = _set_remove(seed_items, seed_pos, n_seed, focus)
        _penalties(n_fill, fill_target, n_kind, pen_lo, pen_hi, pen)
        n_cand = 0
        for m in range(around.shape[1]):
            i = around[focus, m]
            if not mask[i] & NEW:
                continue
            k0 = kinds[i]
            if p == 1:
                n_cand = _p1_candidates(alive, cnt, state, vshift, nb, i, k0, pen, n_cand,
                                        cand_cell, cand_kind, cand_e, cand_dv)  # fmt: skip
                continue
            for k in range(4):
                if k == k0:
                    continue
                if p == 2:
                    dv, do = _score_p2(
                        alive, cnt, frozen, osc_ok, state, around, i, k, new1, dl, dc
                    )
                else:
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
        if use_tab:
            j = _draw_tab(cand_dv, cand_do, cand_kind, n_cand, tab, dv_off, do_off, pen, ek,
                          temperature, rng)  # fmt: skip
        if j < 0:
            j = _draw(cand_e, n_cand, temperature, rng)
        i = cand_cell[j]
        n_kind[kinds[i]] -= 1
        kinds[i] = cand_kind[j]
        n_kind[cand_kind[j]] += 1
        n_log = _set_cell(alive, cnt, frozen, nb, squares, i, cand_kind[j], log)
        cur += 1
        n_aff = _affected(i, log, n_log, p, nb, stamp, cur, aff)
        for m in range(n_aff):
            a = aff[m]
            state[a] = _cell_state(alive, cnt, frozen, osc_ok, a)
            if p == 1:
                _p1_shift(alive, cnt, frozen, vshift, a)

            if mask[a] & VIOL and state[a] >= 2:
                n_bad = _set_add(bad, bad_pos, n_bad, a)
            else:
                n_bad = _set_remove(bad, bad_pos, n_bad, a)
    return MAX_ITER, limit
