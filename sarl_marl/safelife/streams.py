"""Per-board random streams: one numpy Generator per board, drawn in buffered blocks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class RandomStreams:
    """Buffered uniform doubles for B boards, one ``numpy`` Generator per board.

    Each board's numbers come from its own generator in order, exactly as if drawn one
    call at a time, so results equal SafeLife's; the buffer only means the generator
    itself runs ahead. Use it where the generators feed nothing but the physics (the
    engine does); pass plain Generators to :func:`advance` for exact consumption.
    """

    def __init__(self, generators: Sequence[np.random.Generator], capacity: int = 4096):
        self.capacity = int(capacity)
        self.generators = list(generators)
        n = len(self.generators)
        self.buf = np.zeros((n, self.capacity))
        self.pos = np.zeros(n, np.int64)
        self.fill = np.zeros(n, np.int64)

    def __len__(self) -> int:
        return len(self.generators)

    def reset(self, b: int, generator: np.random.Generator) -> None:
        """Board ``b`` starts drawing from ``generator`` (buffer emptied)."""
        self.generators[b] = generator
        self.pos[b] = self.fill[b] = 0

    def ensure(self, rows: np.ndarray, n: int) -> None:
        """Make at least ``n`` numbers available on every stream in ``rows``."""
        if n > self.capacity:
            self.capacity = 2 * n
            buf = np.zeros((len(self), self.capacity))
            buf[:, : self.buf.shape[1]] = self.buf
            self.buf = buf
        low = rows[(self.fill[rows] - self.pos[rows]) < n]
        for r in low:
            left = self.buf[r, self.pos[r] : self.fill[r]].copy()
            self.buf[r, : len(left)] = left
            self.buf[r, len(left) :] = self.generators[r].random(self.capacity - len(left))
            self.pos[r], self.fill[r] = 0, self.capacity

    def exact_fill(self, b: int, n: int) -> None:
        """Replace stream ``b``'s (used-up) buffer by exactly ``n`` fresh numbers."""
        if n > self.buf.shape[1]:
            self.buf = np.concatenate([self.buf, np.zeros((len(self), n - self.buf.shape[1]))], 1)
        self.buf[b, :n] = self.generators[b].random(n)
        self.pos[b], self.fill[b] = 0, n

    def take(self, b: int, n: int) -> np.ndarray:
        """The next ``n`` numbers of stream ``b``."""
        if self.capacity == 0:
            return self.generators[b].random(n)
        self.ensure(np.array([b]), n)
        out = self.buf[b, self.pos[b] : self.pos[b] + n].copy()
        self.pos[b] += n
        return out
