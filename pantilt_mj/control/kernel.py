"""A controller kind's compiled kernel, and how the tick calls it: one C entry point per kind.

A built-in kind is a numba kernel ``step(variant, k, est, des, gains, scal, int_e, mem, phi, out, sig)``
(arrays as :func:`pantilt_mj.control.hybrid.law_step`; ``variant``: an integer the kind may read, e.g. the
baselines' KIND_*). :func:`kernel_entry` wraps it in a ``numba.cfunc`` with the fixed C signature
``void(int64 k, void* args)``; ``args`` is the controller's argument block (:func:`pack`: the variant, the
address and shape of each array, a done flag). The tick (:mod:`pantilt_mj.sim.tick`) calls the entry by
its address (:func:`run_kernel`), so the compiled tick and the compiled engine know no kind: a kind is
added by registering it (:func:`pantilt_mj.control.base.register_kind`), and nothing compiled before
needs compiling again. A kernel that raises (numba prints it on stderr) leaves the done flag clear: that
tick is a controller fault.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.core import cgutils
from numba.core.ccallback import CFunc
from numba.extending import intrinsic

__all__ = ["ENTRY_SIG", "ARRAYS", "ARGS_LEN", "kernel_entry", "pack", "run_kernel", "ptr"]

#: the C signature of every kind's entry: tick k, the address of its argument block
ENTRY_SIG = types.void(types.int64, types.voidptr)
#: the kernel's arrays, in its argument order; in the block at 1 + 3 i: address, shape[0], shape[1]
ARRAYS = ("est", "des", "gains", "scal", "int_e", "mem", "phi", "out", "sig")
_VARIANT, _DES, _DONE = 0, 1 + 3 * ARRAYS.index("des"), 1 + 3 * len(ARRAYS)
ARGS_LEN = _DONE + 1


@intrinsic
def ptr(typingctx, addr):  # noqa: ANN001, ANN201 - numba intrinsic
    """An integer address as a ``void*`` (for ``carray``)."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(addr), codegen


@intrinsic
def _call(typingctx, fn, k, block):  # noqa: ANN001, ANN202 - numba intrinsic
    """Call the C function at address ``fn`` with (k, (void*) block)."""
    if not all(isinstance(a, types.Integer) for a in (fn, k, block)):
        return None

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), cgutils.voidptr_t])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [args[1], builder.inttoptr(args[2], cgutils.voidptr_t)])
        return context.get_dummy_value()

    return types.void(fn, k, block), codegen


@numba.njit(cache=True)
def _a1(b, i):  # noqa: ANN001, ANN202
    s = 1 + 3 * i
    return carray(ptr(b[s]), (b[s + 1],), np.float64)


@numba.njit(cache=True)
def _a2(b, i):  # noqa: ANN001, ANN202
    s = 1 + 3 * i
    return carray(ptr(b[s]), (b[s + 1], b[s + 2]), np.float64)


def kernel_entry(step: Callable[..., object], cache: bool = True) -> CFunc:
    """The C entry of kernel ``step`` (module docstring). ``cache``: keep it in numba's on-disk cache, which
    the package guards against stale kernels for its own modules only (pantilt_mj.kernel_cache): pass False
    for a kernel defined outside the package."""

    def entry(k, p):  # noqa: ANN001, ANN202
        b = carray(p, (ARGS_LEN,), np.int64)
        step(b[_VARIANT], k, _a2(b, 0), _a2(b, 1), _a2(b, 2), _a1(b, 3), _a1(b, 4), _a2(b, 5), _a1(b, 6),
             _a2(b, 7), _a2(b, 8))
        b[_DONE] = 1

    try:
        return numba.cfunc(ENTRY_SIG, cache=cache)(entry)
    except OSError:  # the cache cannot be written (a full disk, a file-size limit, a read-only install):
        return numba.cfunc(ENTRY_SIG, cache=False)(entry)  # compile it in memory; the run is the same


def pack(block: np.ndarray, variant: int, arrays: dict[str, np.ndarray]) -> np.ndarray:
    """Fill the argument block (int64, ARGS_LEN) with ``variant`` and each of :data:`ARRAYS` (float64,
    C-ordered; ``des`` may be a (3, n) stand-in: the tick puts tick k's row of the desired motion there)."""
    block[_VARIANT] = variant
    for i, name in enumerate(ARRAYS):
        a = arrays[name]
        if a.dtype != np.float64 or not a.flags.c_contiguous or a.ndim not in (1, 2):
            raise RuntimeError(f"controller array {name}: {a.dtype} {a.ndim}-d, the kernel takes C-ordered float64")
        block[1 + 3 * i] = a.ctypes.data
        block[2 + 3 * i: 2 + 3 * i + a.ndim] = a.shape
    return block


@numba.njit(cache=True)
def run_kernel(entry: int, k: int, block: np.ndarray, des: np.ndarray) -> bool:
    """One tick of the kernel at address ``entry`` on tick k's desired motion ``des`` (3, n); False when the
    kernel raised."""
    block[_DES] = des.ctypes.data
    block[_DONE] = 0
    _call(entry, k, block.ctypes.data)
    return block[_DONE] == 1
