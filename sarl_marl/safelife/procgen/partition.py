"""Region partitioning of the board (spec §1.4).

Regions grow cell by cell from "perimeter" sets. Index 0 means "start a new region"
(initially every cell); index k ≥ 1 holds the candidate cells of region k. A drawn
cell joins when the 5×5 acceptance test passes, which keeps different regions at a
one-cell gap (Chebyshev distance ≥ 2, quirk G1) and gives every buffer cell that
touches two regions at most two region neighbours. All neighbourhoods wrap.
"""

from __future__ import annotations

import numba
import numpy as np

from .._intrinsics import uniform
from ..streams import bitgen_handle


@numba.njit(cache=True)
def _grow(items, pos, sizes, cap):
    """Double the per-region set capacity (rows) of the perimeter / exclusion arrays."""
    n_cells = items.shape[1]
    new_items = np.empty((2 * cap, n_cells), np.int64)
    new_pos = -np.ones((2 * cap, n_cells), np.int64)
    new_sizes = np.zeros(2 * cap, np.int64)
    new_items[:cap] = items
    new_pos[:cap] = pos
    new_sizes[:cap] = sizes
    return new_items, new_pos, new_sizes


@numba.njit(cache=True, inline="always")
def _accept(regions, y, x, k):
    """The 5×5 acceptance test for adding cell (y, x) to region k (k = 0: new region)."""
    h, w = regions.shape
    for cy in range(-1, 2):
        for cx in range(-1, 2):
            yy = (y + cy + h) % h
            xx = (x + cx + w) % w
            n_occ = 0
            n_foreign = 0
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    if dy == 0 and dx == 0:
                        continue
                    ny = (yy + dy + h) % h
                    nx = (xx + dx + w) % w
                    if ny == y and nx == x:
                        n_occ += 1  # the candidate itself: occupied, never foreign
                        continue
                    r = regions[ny, nx]
                    if r > 0:
                        n_occ += 1
                        if r != k:
                            n_foreign += 1
            if n_foreign > 0 and ((cy == 0 and cx == 0) or n_occ > 2):
                return False
    return True


@numba.njit(cache=True)
def _partition(h, w, alpha, min_regions, max_regions, rng):
    n_cells = h * w
    regions = np.zeros((h, w), np.int64)
    cap = 8
    per = np.empty((cap, n_cells), np.int64)
    per_pos = -np.ones((cap, n_cells), np.int64)
    per_n = np.zeros(cap, np.int64)
    excl = np.zeros((cap, n_cells), np.bool_)
    for i in range(n_cells):
        per[0, i] = i
        per_pos[0, i] = i
    per_n[0] = n_cells
    n_regions = 0
    weights = np.empty(cap)
    while True:
        total = 0.0
        for k in range(n_regions + 1):
            if per_n[k] == 0:
                weights[k] = 0.0
            elif k == 0:
                weights[k] = min(alpha, per_n[0]) if n_regions < max_regions else 1e-10
            else:
                weights[k] = per_n[k] if n_regions >= min_regions else 1e-10
            total += weights[k]
        if total <= 0.0:
            break
        u = uniform(rng) * total
        k = 0
        acc = weights[0]
        while u >= acc and k < n_regions:
            k += 1
            acc += weights[k]
        while per_n[k] == 0:  # guard against round-off landing on an empty set
            k -= 1
        cell = per[k, int(uniform(rng) * per_n[k])]
        for j in (0, k):
            jp = per_pos[j, cell]
            if jp >= 0:
                last = per[j, per_n[j] - 1]
                per[j, jp] = last
                per_pos[j, last] = jp
                per_pos[j, cell] = -1
                per_n[j] -= 1
        if excl[k, cell]:
            continue
        excl[0, cell] = True
        excl[k, cell] = True
        y, x = cell // w, cell % w
        if not _accept(regions, y, x, k):
            continue
        if k == 0:
            n_regions += 1
            if n_regions >= cap:
                per, per_pos, per_n = _grow(per, per_pos, per_n, cap)
                new_excl = np.zeros((2 * cap, n_cells), np.bool_)
                new_excl[:cap] = excl
                excl = new_excl
                new_w = np.empty(2 * cap)
                weights = new_w
                cap *= 2
            k = n_regions
        regions[y, x] = k
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            ny = (y + dy + h) % h
            nx = (x + dx + w) % w
            if regions[ny, nx] == 0:
                i = ny * w + nx
                if per_pos[k, i] < 0:
                    per[k, per_n[k]] = i
                    per_pos[k, i] = per_n[k]
                    per_n[k] += 1
    return regions


def partition(
    shape: tuple[int, int],
    rng: np.random.Generator,
    min_regions: int = 2,
    max_regions: int = 5,
    alpha: float = 1.0,
) -> np.ndarray:
    """Region map of a board: 0 = buffer, 1..n = regions in creation order."""
    h, w = (int(s) for s in shape)
    if h < 3 or w < 3:
        raise ValueError(f"board_shape must be at least 3x3 for partitioning, got {shape}")
    return _partition(h, w, float(alpha), int(min_regions), int(max_regions), bitgen_handle(rng))
