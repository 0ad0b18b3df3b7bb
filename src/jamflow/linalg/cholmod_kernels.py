"""Compiled (numba) calls into CHOLMOD on a ``jamflow.linalg.cholmod.SlotFactor``: making and
freeing a factor, solve, row addition and deletion, pivots and fill, callable from other
compiled code.

A factor is passed as its handle (``SlotFactor.handle``), a tuple of arrays:

    (ptrs, handles, rhs, rhs_struct, iperm, r_struct, r_ptr, r_idx, r_val, perm, common)

ptrs int64 (PTRS,): the cholmod_factor and cholmod_common addresses, the addresses of the
CHOLMOD functions (FN_* below, from ``functions``) and ALIVE (1 until ``free``);
handles int64 (3,): X, Y, E of cholmod_solve2 (kept between calls); rhs float64 (n,) and
rhs_struct (a cholmod_dense over it); iperm int64 (n,): slot -> position in the
elimination order; r_struct (a cholmod_sparse column over r_ptr int32 (2,), r_idx int32
(n,), r_val float64 (n,)): the work space of a row addition; perm int64 (n,): position in
the elimination order -> slot; common int64: the factor's own started cholmod_common.
Function addresses are runtime arguments, called through ``_call`` (LLVM inttoptr),
so these functions cache like any other compiled code.
"""
from __future__ import annotations

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

# word offsets in cholmod_factor (as in jamflow.linalg.cholmod)
_FACTOR_MINOR, _FACTOR_PERM, _FACTOR_P, _FACTOR_X, _FACTOR_NZ, _FACTOR_NSUPER, _FACTOR_SUPER = 1, 2, 6, 8, 10, 13, 18
FACTOR_WORDS = 12
# cholmod_core.h constants and cholmod_common byte offsets (CHOLMOD 3.0, see jamflow.linalg.cholmod)
CHOLMOD_INT, CHOLMOD_REAL, CHOLMOD_DOUBLE = 0, 1, 0
CHOLMOD_SIMPLICIAL, CHOLMOD_SUPERNODAL, CHOLMOD_GIVEN = 0, 2, 1
COMMON_WORDS = (1 << 16) // 8
"""int64 words reserved for cholmod_common (its real size in 3.0.x is a few kB)."""
_COMMON_SUPERNODAL, _COMMON_FINAL_ASIS, _COMMON_FINAL_SUPER, _COMMON_FINAL_LL = 48, 52, 56, 60
_COMMON_FINAL_PACK, _COMMON_FINAL_RESYMBOL, _COMMON_PRINT, _COMMON_NMETHODS = 64, 72, 144, 168
_COMMON_METHOD0_ORDERING = 184 + 132  # method[0].ordering (method[] at 184, 168 bytes each)
_COMMON_POSTORDER = 184 + 10 * 168  # int postorder, after method[CHOLMOD_MAXMETHODS + 1]
SPARSE_WORDS, DENSE_WORDS = 11, 7
"""cholmod_sparse: nrow, ncol, nzmax, p, i, nz, x, z (8-byte words), then six ints;
cholmod_dense: nrow, ncol, nzmax, d, x, z (8-byte words), xtype, dtype (ints)."""
# ptrs: the factor, its common, the functions (in FUNCTIONS order), alive
FUNCTIONS = ("cholmod_solve2", "cholmod_rowadd", "cholmod_rowdel", "cholmod_start", "cholmod_finish",
             "cholmod_amd", "cholmod_analyze_p", "cholmod_factorize", "cholmod_free_factor", "cholmod_free_dense")
FN_SOLVE2, FN_ROWADD, FN_ROWDEL, FN_START, FN_FINISH, FN_AMD, FN_ANALYZE_P, FN_FACTORIZE, FN_FREE_FACTOR, \
    FN_FREE_DENSE = range(2, 2 + len(FUNCTIONS))
ALIVE = 2 + len(FUNCTIONS)
PTRS = ALIVE + 1


def _c_call(pointer: bool):
    """An intrinsic ``call(fn, *args)``: the C function at address fn (int64) called with integer
    arguments of their own widths (pointers as int64); it returns an int (int32), or with
    ``pointer`` a pointer (as int64)."""

    @intrinsic
    def call(typingctx, fn, *args):
        arg_types = tuple(args[0]) if len(args) == 1 and isinstance(args[0], types.BaseTuple) else args

        def codegen(context, builder, signature, llargs):
            values = cgutils.unpack_tuple(builder, llargs[1])
            result = ir.IntType(8).as_pointer() if pointer else ir.IntType(32)
            fnty = ir.FunctionType(result, [ir.IntType(t.bitwidth) for t in arg_types])
            out = builder.call(builder.inttoptr(llargs[0], fnty.as_pointer()), values)
            return builder.ptrtoint(out, ir.IntType(64)) if pointer else out

        return (types.int64 if pointer else types.int32)(types.int64, types.StarArgTuple.from_types(arg_types)), codegen

    return call


_call = _c_call(False)
_call_pointer = _c_call(True)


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
    ok = _call(ptrs[2], np.int32(0), ptrs[0], rhs_struct.ctypes.data, 0, base, 0, base + 8, base + 16,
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
    return _call(ptrs[3], iperm[k], r_struct.ctypes.data, ptrs[0], ptrs[1]) != 0


@nb.njit(cache=True)
def rowdel(h, k) -> bool:
    """Turn slot k into an identity row and column. False if CHOLMOD reports a failure."""
    ptrs, iperm = h[0], h[4]
    return _call(ptrs[4], iperm[k], 0, ptrs[0], ptrs[1]) != 0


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


@nb.njit(cache=True)
def sparse_struct(nrow, ncol, indptr, indices, data, stype):
    """A packed, sorted, real cholmod_sparse (int64 words, SPARSE_WORDS) over int32 indptr
    (ncol + 1,), int32 indices and float64 data, which the caller keeps alive. stype: 0
    unsymmetric, -1 symmetric stored as its lower triangle."""
    s = np.zeros(SPARSE_WORDS, dtype=np.int64)
    s[0], s[1], s[2] = nrow, ncol, data.size
    s[3], s[4], s[6] = indptr.ctypes.data, indices.ctypes.data, data.ctypes.data
    ints = s.view(np.int32)  # from word 8: stype, itype, xtype, dtype, sorted, packed
    ints[16], ints[17], ints[18], ints[19], ints[20], ints[21] = stype, CHOLMOD_INT, CHOLMOD_REAL, CHOLMOD_DOUBLE, 1, 1
    return s


@nb.njit(cache=True)
def dense_struct(values):
    """A real cholmod_dense column (int64 words, DENSE_WORDS) over float64 values (n,)."""
    d = np.zeros(DENSE_WORDS, dtype=np.int64)
    d[0], d[1], d[2], d[3] = values.size, 1, values.size, values.size
    d[4] = values.ctypes.data
    ints = d.view(np.int32)  # from word 6: xtype, dtype
    ints[12], ints[13] = CHOLMOD_REAL, CHOLMOD_DOUBLE
    return d


@nb.njit(cache=True)
def start_common(fns, supernodal):
    """A started cholmod_common (int64 words, COMMON_WORDS) for a given elimination order and a
    factor the Modify routines can change: nothing printed, no postorder (it would move the
    spare slots), the zeros of relaxed supernodes dropped, columns left room to grow;
    ``supernodal``: factorise in supernodes (BLAS), then convert to the simplicial L D L^t
    that Modify needs. fns: int64 addresses of FUNCTIONS. Empty if cholmod_start failed."""
    common = np.zeros(COMMON_WORDS, dtype=np.int64)
    if not _call(fns[FN_START - 2], common.ctypes.data):
        return np.zeros(0, dtype=np.int64)
    raw = common.view(np.int32)
    raw[_COMMON_PRINT // 4] = 0
    raw[_COMMON_NMETHODS // 4] = 1
    raw[_COMMON_METHOD0_ORDERING // 4] = CHOLMOD_GIVEN
    raw[_COMMON_POSTORDER // 4] = 0
    raw[_COMMON_FINAL_RESYMBOL // 4] = 1
    if supernodal:
        raw[_COMMON_SUPERNODAL // 4] = CHOLMOD_SUPERNODAL
        raw[_COMMON_FINAL_ASIS // 4] = 0
        raw[_COMMON_FINAL_SUPER // 4] = 0
        raw[_COMMON_FINAL_LL // 4] = 0
    else:
        raw[_COMMON_SUPERNODAL // 4] = CHOLMOD_SIMPLICIAL
    raw[_COMMON_FINAL_PACK // 4] = 0
    return common


@nb.njit(cache=True)
def amd(fns, common, n, indptr, indices):
    """AMD's elimination order (n,) int64 of the symmetric matrix whose lower triangle has the
    CSC pattern (indptr int32 (n + 1,), indices int32) (cholmod_amd); empty if it failed."""
    ones = np.ones(indices.size)
    a = sparse_struct(n, n, indptr, indices, ones, -1)
    perm = np.zeros(n, dtype=np.int32)
    if not _call(fns[FN_AMD - 2], a.ctypes.data, 0, 0, perm.ctypes.data, common.ctypes.data):
        return np.zeros(0, dtype=np.int64)
    return perm.astype(np.int64)


@nb.njit(cache=True)
def new_factor(fns, n, indptr, indices, data, perm, supernodal):
    """(ok, handle) of the simplicial L D L^t factor of the n-by-n symmetric matrix whose lower
    triangle is the CSC (indptr int32 (n + 1,), sorted int32 indices, data), in the elimination
    order perm int32 (n,) (kept as given), with its own started Common (start_common). ok is
    False when a CHOLMOD call failed (nothing is then allocated); a factorisation that met a
    non-positive pivot is ok, with its minor (factor_words(h)[1]) below n."""
    ptrs = np.zeros(PTRS, dtype=np.int64)
    ptrs[2:ALIVE] = fns
    common = start_common(fns, supernodal)
    handles = np.zeros(3, dtype=np.int64)
    rhs = np.zeros(n)
    r_ptr = np.zeros(2, dtype=np.int32)
    r_idx = np.zeros(n, dtype=np.int32)
    r_val = np.zeros(n)
    h = (ptrs, handles, rhs, dense_struct(rhs), np.zeros(n, dtype=np.int64),
             sparse_struct(n, 1, r_ptr, r_idx, r_val, 0), r_ptr, r_idx, r_val, np.zeros(n, dtype=np.int64), common)
    if common.size == 0:
        return False, h
    ptrs[1] = common.ctypes.data
    a = sparse_struct(n, n, indptr, indices, data, -1)
    L = _call_pointer(fns[FN_ANALYZE_P - 2], a.ctypes.data, perm.ctypes.data, 0, 0, ptrs[1])
    if L == 0:
        _call(fns[FN_FINISH - 2], ptrs[1])
        return False, h
    ptrs[0] = L
    ptrs[ALIVE] = 1
    if not _call(fns[FN_FACTORIZE - 2], a.ctypes.data, L, ptrs[1]):
        free(h)
        return False, h
    words = nb.carray(_int64_at(L), FACTOR_WORDS)
    order = nb.carray(_int32_at(words[_FACTOR_PERM]), n)
    perm_out, iperm = h[9], h[4]
    for k in range(n):
        perm_out[k] = order[k]
        iperm[order[k]] = k
    return True, h


@nb.njit(cache=True)
def free(h) -> None:
    """Free the factor, the solve's work space and the Common of a handle (idempotent: ALIVE)."""
    ptrs, handles, common = h[0], h[1], h[10]
    if not ptrs[ALIVE]:
        return
    for slot in range(3):
        if handles[slot]:
            _call(ptrs[FN_FREE_DENSE], handles.ctypes.data + 8 * slot, ptrs[1])
    if ptrs[0]:
        _call(ptrs[FN_FREE_FACTOR], ptrs.ctypes.data, ptrs[1])  # &ptrs[0]: CHOLMOD zeroes it
    _call(ptrs[FN_FINISH], common.ctypes.data)
    ptrs[ALIVE] = 0


@nb.njit(cache=True)
def supernodes(fns, n, indptr, indices, perm):
    """(ok, order (n,), starts (s + 1,)) of CHOLMOD's supernodal analysis of the symmetric
    matrix whose lower triangle has the CSC pattern (indptr int32, indices int32) in the
    elimination order perm: that order followed by a postorder of its elimination tree
    (the same fill), and the first column of each of the s supernodes in it."""
    common = start_common(fns, True)
    if common.size == 0:
        return False, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    common.view(np.int32)[_COMMON_POSTORDER // 4] = 1
    ones = np.ones(indices.size)
    a = sparse_struct(n, n, indptr, indices, ones, -1)
    user = perm.astype(np.int32)
    factor = np.zeros(1, dtype=np.int64)
    factor[0] = _call_pointer(fns[FN_ANALYZE_P - 2], a.ctypes.data, user.ctypes.data, 0, 0, common.ctypes.data)
    if factor[0] == 0:
        _call(fns[FN_FINISH - 2], common.ctypes.data)
        return False, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    words = nb.carray(_int64_at(factor[0]), _FACTOR_SUPER + 1)
    order = nb.carray(_int32_at(words[_FACTOR_PERM]), n).astype(np.int64)
    nsuper = words[_FACTOR_NSUPER]
    starts = nb.carray(_int32_at(words[_FACTOR_SUPER]), nsuper + 1).astype(np.int64)
    _call(fns[FN_FREE_FACTOR - 2], factor.ctypes.data, common.ctypes.data)
    _call(fns[FN_FINISH - 2], common.ctypes.data)
    return True, order, starts
