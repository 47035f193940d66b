"""Fences, tree lattices and small wrapped-grid helpers for region population (§1.6–1.7).

A fence is built on the edge of an area so that no cell outside the area keeps three
or more non-fence area cells in its 3×3 block (nothing can be born outside from the
area alone); a second pass removes fence cells that turned out unnecessary.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _dilate(mask, radius, out):
    h, w = mask.shape
    rows = np.zeros((h, w), np.bool_)
    for y in range(h):
        for x in range(w):
            if mask[y, x]:
                for d in range(-radius, radius + 1):
                    rows[(y + d + h) % h, x] = True
    for y in range(h):
        for x in range(w):
            if rows[y, x]:
                for d in range(-radius, radius + 1):
                    out[y, (x + d + w) % w] = True


def dilate(mask: np.ndarray, radius: int = 1) -> np.ndarray:
    """Wrapped dilation of a boolean mask by a square of side ``2·radius + 1``."""
    mask = np.ascontiguousarray(mask, dtype=bool)
    if radius <= 0:
        return mask.copy()
    radius = min(int(radius), max(mask.shape))
    out = np.zeros(mask.shape, bool)
    _dilate(mask, radius, out)
    return out


@numba.njit(cache=True)
def _block_sum(arr, out):
    h, w = arr.shape
    for y in range(h):
        for x in range(w):
            s = 0
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    s += arr[(y + dy + h) % h, (x + dx + w) % w]
            out[y, x] = s


def block_sum(arr: np.ndarray) -> np.ndarray:
    """Wrapped sum over the 3×3 block of every cell (int64)."""
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    out = np.empty(arr.shape, np.int64)
    _block_sum(arr, out)
    return out


@numba.njit(cache=True, inline="always")
def _block_add(counts, y, x, d):
    h, w = counts.shape
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            counts[(y + dy + h) % h, (x + dx + w) % w] += d


@numba.njit(cache=True, inline="always")
def _block_max(counts, y, x):
    h, w = counts.shape
    m = counts[y, x]
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            v = counts[(y + dy + h) % h, (x + dx + w) % w]
            if v > m:
                m = v
    return m


@numba.njit(cache=True)
def _fence_passes(counts, edge_order, fence, fence_order_u):
    """First pass adds fences on edge cells, second removes unnecessary ones."""
    h, w = counts.shape
    n_fence = 0
    fences = np.empty(len(edge_order), np.int64)
    for i in edge_order:
        y, x = i // w, i % w
        if _block_max(counts, y, x) >= 3:
            fence[y, x] = True
            _block_add(counts, y, x, -1)
            fences[n_fence] = i
            n_fence += 1
    order = np.argsort(fence_order_u[:n_fence])
    for j in order:
        i = fences[j]
        y, x = i // w, i % w
        if _block_max(counts, y, x) < 2:
            fence[y, x] = False
            _block_add(counts, y, x, 1)


def build_fence(area: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Boolean fence cells on the edge of ``area`` (before thinning), spec §1.7."""
    area = area.astype(bool)
    n_area = block_sum(area.astype(np.int64))
    edge = area & (block_sum((~area).astype(np.int64)) > 0)
    counts = np.where(area, 0, n_area)
    edge_idx = np.flatnonzero(edge.reshape(-1))
    edge_order = rng.permutation(edge_idx)
    fence = np.zeros(area.shape, bool)
    _fence_passes(counts, edge_order, fence, rng.random(len(edge_idx)))
    return fence


def tree_lattice(shape: tuple[int, int], spacing: int = 5, stagger: bool = True) -> np.ndarray:
    """Boolean lattice of tree positions over the whole board (table in spec §1.6)."""
    if stagger:
        if spacing <= 3:
            cols, rows, shift = 3, 3, 1
        elif spacing == 4:
            cols, rows, shift = 10, 1, 3
        elif spacing == 5:
            cols, rows, shift = 13, 1, 5
        else:
            cols, rows, shift = 6, 3, 3
    else:
        if spacing < 1:
            raise ValueError(f"tree_lattice.spacing must be >= 1, got {spacing}")
        cols, rows, shift = spacing, spacing, 0
    r = np.arange(shape[0])[:, None]
    col = np.arange(shape[1])[None, :]
    return (r % rows == 0) & ((col + (r // rows) * shift) % cols == 0)
