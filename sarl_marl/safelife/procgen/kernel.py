"""Incremental time-layer state of the pattern search (spec §1.8); see :mod:`.search`.

State: ``p`` time layers of aliveness over a flat (H·W) region board, the 3×3 live
counts of every layer (the block includes the cell), the frozen flags, and the cached
state of every cell (violations × 2 + oscillates). Layers ``1..p-1`` follow layer 0
under the simplified rule (frozen cells never change; life survives with 3 or 4 live
cells in its block, an empty cell with exactly 3 is born; trees count as live). A
change is applied in place with an undo log, so scoring touches only the cells whose
state can change.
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


@numba.njit(cache=True, inline="always")
def _set_add(items, pos, n, i):
    if pos[i] < 0:
        items[n] = i
        pos[i] = n
        n += 1
    return n


@numba.njit(cache=True, inline="always")
def _set_remove(items, pos, n, i):
    k = pos[i]
    if k >= 0:
        last = items[n - 1]
        items[k] = last
        pos[last] = k
        pos[i] = -1
        n -= 1
    return n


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


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True, inline="always")
def _undo(alive, cnt, nb, log, n_log):
    for k in range(n_log - 1, -1, -1):
        t, i = log[k, 0], log[k, 1]
        new = 1 - alive[t, i]
        alive[t, i] = new
        d = 1 if new else -1
        for j in range(9):
            cnt[t, nb[i, j]] += d


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True, inline="always")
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
