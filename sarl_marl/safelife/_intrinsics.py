"""Two machine-level operations numba has no spelling for, as numba intrinsics.

* :func:`next_double` calls a numpy bit generator's C ``next_double(state)`` through
  its function pointer (``bit_generator.ctypes``), so kernels draw exactly the numbers
  ``Generator.random()`` would, without a round trip to Python (:func:`uniform` reads
  the two addresses from one small array, cheaper to pass than a Generator).
* :func:`store_u64` stores 8 bytes at any byte offset of a uint8 array (unaligned), so
  a 15-byte observation pixel is written in two overlapping stores, not 15.
"""

from __future__ import annotations

import numba
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

_I64P = ir.IntType(64).as_pointer()


@intrinsic
def next_double(typingctx, fn, state):
    """``double fn(void *state)`` for integer addresses ``fn`` and ``state``."""
    sig = types.float64(types.intp, types.intp)

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.DoubleType(), [cgutils.voidptr_t])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(callee, [builder.inttoptr(args[1], cgutils.voidptr_t)])

    return sig, codegen


@intrinsic
def store_u64(typingctx, arr, offset, value):
    """``arr[offset:offset + 8] = value`` (little-endian bytes) for a uint8 array.

    The caller guarantees ``0 <= offset <= arr.size - 8``; nothing is checked.
    """
    if not (isinstance(arr, types.Array) and arr.dtype == types.uint8):
        return None
    sig = types.void(arr, types.int64, types.uint64)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, value=args[0])
        ptr = cgutils.pointer_add(builder, ary.data, args[1], return_type=_I64P)
        builder.store(args[2], ptr, align=1)
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, inline="always")
def uniform(bitgen):
    """One ``Generator.random()`` draw inside numba code, from ``bitgen = [fn, state]``
    (:func:`sarl_marl.safelife.streams.bitgen_handle`)."""
    return next_double(bitgen[0], bitgen[1])
