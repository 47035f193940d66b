"""Per-board random streams: one numpy Generator per board, drawn from compiled kernels.

SafeLife draws one uniform double per spawn test from its generator (spec §2.2, §7).
Calling back into Python for each draw, or drawing ahead in blocks, costs more than the
board update itself. Every numpy ``BitGenerator`` exposes its C ``next_double`` function
and state through ``bit_generator.ctypes``, so the kernels call it directly:
``_intrinsics.next_double(fn[b], state[b])`` is the very number ``generators[b].random()`` would
have returned next, and the generator is left exactly where one-at-a-time drawing
leaves it. Nothing runs ahead, so a generator can be shared with other code.

The addresses are bound to the live generator objects: the streams keep the generators
alive, and pickling or copying rebinds them to the copies. The kernels do not take the
generator's lock (they run without the GIL): do not draw from a board's generator in
another thread while a step that uses it runs.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import numpy as np


def _handles(generator: np.random.Generator) -> tuple[int, int]:
    if not isinstance(generator, np.random.Generator):
        raise ValueError(f"need a numpy.random.Generator, got {type(generator).__name__}")
    c = generator.bit_generator.ctypes
    return ctypes.cast(c.next_double, ctypes.c_void_p).value, int(c.state_address)


def bitgen_handle(generator: np.random.Generator) -> np.ndarray:
    """``[next_double address, state address]`` of a Generator, for ``_intrinsics.uniform``.

    Valid while ``generator`` lives; the caller keeps it alive.
    """
    return np.array(_handles(generator), np.intp)


class RandomStreams:
    """One ``numpy.random.Generator`` per board, callable from the physics kernels.

    ``fn[b]`` and ``state[b]`` are the C ``next_double`` address and state address of
    board ``b``'s bit generator (0 for a board without one, which must not be stepped).
    """

    def __init__(self, generators: Sequence[np.random.Generator | None]):
        n = len(generators)
        self.generators: list[np.random.Generator | None] = [None] * n
        self.fn = np.zeros(n, np.intp)
        self.state = np.zeros(n, np.intp)
        for b, g in enumerate(generators):
            if g is not None:
                self.reset(b, g)

    def __len__(self) -> int:
        return len(self.generators)

    def reset(self, b: int, generator: np.random.Generator) -> None:
        """Board ``b`` draws from ``generator`` from now on."""
        self.fn[b], self.state[b] = _handles(generator)
        self.generators[b] = generator

    def check(self, rows: np.ndarray | slice) -> None:
        """Raise unless every stream in ``rows`` (indices or a slice) has a generator."""
        if self.fn[rows].all():
            return
        index = np.arange(len(self))[rows]
        missing = index[self.fn[index] == 0]
        raise ValueError(f"boards {missing.tolist()} have no random generator")

    def take(self, b: int, n: int) -> np.ndarray:
        """The next ``n`` numbers of stream ``b`` (as ``generators[b].random(n)``)."""
        self.check(np.array([b]))
        return self.generators[b].random(n)

    def __getstate__(self) -> dict:
        return {"generators": self.generators}

    def __setstate__(self, data: dict) -> None:
        self.__init__(data["generators"])
