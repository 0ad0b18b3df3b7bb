"""Compiled (numba) calls into CHOLMOD on a ``jamflow.linalg.cholmod.SlotFactor``: solve, row
addition and deletion, pivots and fill, callable from other compiled code.

A factor is passed as its handle (``SlotFactor.handle``), a tuple of arrays:

    (ptrs, handles, rhs, rhs_struct, iperm, r_struct, r_ptr, r_idx, r_val, perm)

ptrs int64 (5,): the cholmod_factor and cholmod_common addresses and the addresses
of cholmod_solve2, cholmod_rowadd and cholmod_rowdel; handles int64 (3,): X, Y, E of
cholmod_solve2 (kept between calls); rhs float64 (n,) and rhs_struct (a cholmod_dense
over it); iperm int64 (n,): slot -> position in the elimination order; r_struct (a
cholmod_sparse column over r_ptr int32 (2,), r_idx int32 (n,), r_val float64 (n,)):
the work space of a row addition; perm int64 (n,): position in the elimination
order -> slot. Function addresses are runtime arguments, called
through ``_call4`` / ``_call_solve2`` (LLVM inttoptr), so these functions cache like
any other compiled code.
"""
from __future__ import annotations

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

# word offsets in cholmod_factor (as in jamflow.linalg.cholmod)
_FACTOR_MINOR, _FACTOR_P, _FACTOR_X, _FACTOR_NZ = 1, 6, 8, 10
FACTOR_WORDS = 12


@intrinsic
def _call4(typingctx, fn, a, b, c, d):
    """int fn(size_t, size_t, size_t, size_t) at address fn (int64)."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [i64] * 4)
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])

    return sig, codegen


@intrinsic
def _call_solve2(typingctx, fn, system, a, b, c, d, e, f, g, h):
    """int cholmod_solve2(int sys, eight pointers) at address fn (int64)."""
    sig = types.int32(types.int64, types.int32, *([types.int64] * 8))

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(32)] + [i64] * 8)
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), args[1:])

    return sig, codegen


def _pointer_at(item, llvm_item):
    """An intrinsic: the int64 address -> a numba pointer to ``item`` (for nb.carray)."""

    @intrinsic
    def at(typingctx, address):
        sig = types.CPointer(item)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], llvm_item.as_pointer())

        return sig, codegen

    return at


_int64_at = _pointer_at(types.int64, ir.IntType(64))
_int32_at = _pointer_at(types.int32, ir.IntType(32))
_float64_at = _pointer_at(types.float64, ir.DoubleType())


@nb.njit(cache=True)
def factor_words(h):
    """The leading words of the cholmod_factor (n, minor, Perm, ..., p, i, x, z, nz)."""
    return nb.carray(_int64_at(h[0][0]), FACTOR_WORDS)


@nb.njit(cache=True)
def solve_into(h, b, out) -> bool:
    """out (n,) = A^-1 b (b (n,), slot order); False if CHOLMOD reports a failure."""
    ptrs, handles, rhs, rhs_struct = h[0], h[1], h[2], h[3]
    rhs[:] = b
    base = handles.ctypes.data
    ok = _call_solve2(ptrs[2], np.int32(0), ptrs[0], rhs_struct.ctypes.data, 0, base, 0, base + 8, base + 16,
                      ptrs[1])
    if ok == 0:
        return False
    x_words = nb.carray(_int64_at(handles[0]), 7)
    out[:] = nb.carray(_float64_at(x_words[4]), rhs.size)
    return True


@nb.njit(cache=True)
def rowadd(h, k, rows, values) -> bool:
    """Put column k of A into identity slot k: rows (m,) slot indices (k among them),
    values (m,) the entries A[rows, k]. False if CHOLMOD reports a failure."""
    ptrs, iperm, r_struct, r_ptr, r_idx, r_val = h[0], h[4], h[5], h[6], h[7], h[8]
    m = rows.size
    permuted = np.empty(m, dtype=np.int64)
    for t in range(m):
        permuted[t] = iperm[rows[t]]
    order = np.argsort(permuted)
    for t in range(m):
        r_idx[t] = permuted[order[t]]
        r_val[t] = values[order[t]]
    r_ptr[1] = m
    r_struct[2] = m  # nzmax; the pointers and int fields were set when the handle was made
    return _call4(ptrs[3], iperm[k], r_struct.ctypes.data, ptrs[0], ptrs[1]) != 0


@nb.njit(cache=True)
def rowdel(h, k) -> bool:
    """Turn slot k into an identity row and column. False if CHOLMOD reports a failure."""
    ptrs, iperm = h[0], h[4]
    return _call4(ptrs[4], iperm[k], 0, ptrs[0], ptrs[1]) != 0


@nb.njit(cache=True)
def pivots(h):
    """D (n,) in slot order."""
    iperm = h[4]
    n = iperm.size
    w = factor_words(h)
    p = nb.carray(_int32_at(w[_FACTOR_P]), n + 1)
    x = nb.carray(_float64_at(w[_FACTOR_X]), p[n])
    out = np.empty(n)
    for s in range(n):
        out[s] = x[p[iperm[s]]]
    return out


@nb.njit(cache=True)
def fill(h) -> int:
    """Entries of L, its diagonal included."""
    n = h[4].size
    nz = nb.carray(_int32_at(factor_words(h)[_FACTOR_NZ]), n)
    total = 0
    for j in range(n):
        total += nz[j]
    return total


@nb.njit(cache=True)
def factor_arrays(h):
    """Copies of (p (n + 1,), i, x, nz (n,)) of the simplicial factor, permuted indices."""
    n = h[4].size
    w = factor_words(h)
    p = nb.carray(_int32_at(w[_FACTOR_P]), n + 1)
    size = p[n]
    return (p.copy(), nb.carray(_int32_at(w[_FACTOR_P + 1]), size).copy(),
            nb.carray(_float64_at(w[_FACTOR_X]), size).copy(), nb.carray(_int32_at(w[_FACTOR_NZ]), n).copy())
