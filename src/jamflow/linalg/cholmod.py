"""A typed ctypes binding of SuiteSparse CHOLMOD (Davis; Modify module: Davis & Hager,
SIAM J. Matrix Anal. Appl. 2005), for a sparse L D L^t factor of a symmetric positive
definite matrix that is kept current by adding and deleting rows and columns.

The library is the ``libcholmod`` bundled in the cvxopt manylinux wheel (CHOLMOD 3.0.x,
``cvxopt.libs/``); cvxopt's Python module does not wrap the Modify routines, ctypes
reaches them. This module loads the library and finds its functions' addresses; making a
factor, the calls on it (solve, row changes, pivots) and freeing it are compiled
(``jamflow.linalg.cholmod_kernels``, through those addresses), so that other compiled code
makes them too.

Struct layouts (CHOLMOD 3.0, 64-bit, int indices) are those of ``cholmod_core.h``; only
the leading fields that this module reads or writes are named. ``SlotFactor`` is the
factor of an ``n``-by-``n`` matrix whose unused slots are identity rows and columns, as
``cholmod_rowdel`` leaves them.
"""
from __future__ import annotations

import ctypes
import glob
import importlib.util
import os
from functools import lru_cache

import numpy as np

from jamflow.core.errors import CholmodError, CholmodUnavailable
from jamflow.linalg import cholmod_kernels as kernels


def library_path() -> str:
    """Path of the libcholmod shipped in the installed cvxopt wheel.

    Raises CholmodUnavailable (one line) when cvxopt is not installed or carries no
    libcholmod; JAMFLOW_CHOLMOD=path selects another build of CHOLMOD 3.x."""
    override = os.environ.get("JAMFLOW_CHOLMOD")
    if override:
        if not os.path.isfile(override):
            raise CholmodUnavailable(f"JAMFLOW_CHOLMOD={override} is not a file")
        return override
    spec = importlib.util.find_spec("cvxopt")
    if spec is None or not spec.submodule_search_locations:
        raise CholmodUnavailable("the cvxopt wheel (which bundles CHOLMOD) is not installed: "
                                 "install the locked environment (make venv)")
    site = os.path.dirname(list(spec.submodule_search_locations)[0])
    found = sorted(glob.glob(os.path.join(site, "cvxopt.libs", "libcholmod*.so*")))
    if not found:
        raise CholmodUnavailable(f"no libcholmod in {os.path.join(site, 'cvxopt.libs')} "
                                 "(a cvxopt build without the bundled SuiteSparse)")
    return found[0]


_SIGNATURES = {
    # name: (restype, argtypes); pointers as c_size_t
    "cholmod_start": (ctypes.c_int, [ctypes.c_size_t]),
    "cholmod_finish": (ctypes.c_int, [ctypes.c_size_t]),
    "cholmod_version": (ctypes.c_int, [ctypes.c_size_t]),
    "cholmod_analyze_p": (ctypes.c_size_t, [ctypes.c_size_t] * 5),
    "cholmod_amd": (ctypes.c_int, [ctypes.c_size_t] * 5),
    "cholmod_factorize": (ctypes.c_int, [ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t]),
    "cholmod_free_factor": (ctypes.c_int, [ctypes.c_size_t, ctypes.c_size_t]),
    "cholmod_free_dense": (ctypes.c_int, [ctypes.c_size_t, ctypes.c_size_t]),
    "cholmod_solve2": (ctypes.c_int, [ctypes.c_int] + [ctypes.c_size_t] * 8),
    "cholmod_rowadd": (ctypes.c_int, [ctypes.c_size_t] * 4),
    "cholmod_rowdel": (ctypes.c_int, [ctypes.c_size_t] * 4),
}


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The loaded library, its functions typed (raises CholmodUnavailable)."""
    path = library_path()
    try:
        # cvxopt's extension module links libcholmod and finds its bundled dependencies
        # (AMD, COLAMD, BLAS) through its own run path; once it is loaded, so is the library
        importlib.import_module("cvxopt.cholmod")
    except ImportError as exc:
        raise CholmodUnavailable(f"cannot import cvxopt.cholmod, which loads {path}: {exc}") from None
    try:
        lib = ctypes.CDLL(path)
    except OSError as exc:
        raise CholmodUnavailable(f"cannot load {path}: {exc}") from None
    for name, (restype, argtypes) in _SIGNATURES.items():
        try:
            fn = getattr(lib, name)
        except AttributeError:
            raise CholmodUnavailable(f"{path} does not export {name}") from None
        fn.restype, fn.argtypes = restype, argtypes
    version = np.zeros(3, dtype=np.intc)
    lib.cholmod_version(version.ctypes.data)
    if version[0] != 3:
        raise CholmodUnavailable(f"{path} is CHOLMOD {'.'.join(map(str, version))}; "
                                 "this binding's struct layouts are those of CHOLMOD 3.x")
    return lib


def version() -> tuple[int, int, int]:
    """CHOLMOD's (main, sub, subsub) version."""
    out = np.zeros(3, dtype=np.intc)
    library().cholmod_version(out.ctypes.data)
    return tuple(int(v) for v in out)


@lru_cache(maxsize=1)
def functions() -> np.ndarray:
    """int64 addresses of cholmod_kernels.FUNCTIONS, which compiled code calls."""
    lib = library()
    return np.array([ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in kernels.FUNCTIONS],
                    dtype=np.int64)


@lru_cache(maxsize=1)
def _ordering_common() -> np.ndarray:
    """One started cholmod_common for amd_order, kept for the process (its settings do not
    affect cholmod_amd; starting one costs as much as ordering a small set)."""
    return _started(False)


def _started(supernodal: bool) -> np.ndarray:
    common = kernels.start_common(functions(), supernodal)
    if common.size == 0:
        raise CholmodError("cholmod_start failed")
    return common


def amd_order(n: int, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """AMD's fill-reducing elimination order (n,) of the symmetric matrix whose lower
    triangle has the CSC pattern (indptr, indices) (CHOLMOD's cholmod_amd)."""
    perm = kernels.amd(functions(), _ordering_common(), n, np.ascontiguousarray(indptr, dtype=np.int32),
                       np.ascontiguousarray(indices, dtype=np.int32))
    if perm.size != n:
        raise CholmodError(f"cholmod_amd failed on a {n}-by-{n} matrix")
    return perm


def supernodes(n: int, indptr: np.ndarray, indices: np.ndarray, perm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(order (n,), starts (s + 1,)): the elimination order ``perm`` followed by a postorder
    of its elimination tree (the same fill) and the first column of each of the s
    supernodes of CHOLMOD's supernodal analysis in that order (a symbolic analysis of
    the symmetric matrix whose lower triangle has the CSC pattern (indptr, indices))."""
    ok, order, starts = kernels.supernodes(functions(), n, np.ascontiguousarray(indptr, dtype=np.int32),
                                           np.ascontiguousarray(indices, dtype=np.int32),
                                           np.ascontiguousarray(perm, dtype=np.int64))
    if not ok:
        raise CholmodError(f"cholmod_analyze_p failed on a {n}-by-{n} matrix")
    return order, starts


class SlotFactor:
    """Simplicial L D L^t factor (CHOLMOD) of a symmetric positive definite n-by-n
    matrix A whose unused slots are identity rows and columns.

    Built from the lower triangle of A in CSC form (int32 indptr (n + 1,), int32
    sorted indices, float64 data, diagonal included) in the elimination order
    ``perm`` (n,) (None: AMD's, see amd_order), kept as given (no postorder, which
    would move identity slots placed in it): ``perm`` then holds that order.
    ``supernodal``: factorise in supernodes with
    BLAS, then convert to the simplicial form the row modifications need (faster for
    3D contact networks). ``rowdel(k)`` turns slot k into an identity row and
    column; ``rowadd(k, rows, values)`` puts column k of A (rows in slot indices, the
    diagonal included) into an identity slot; the factor is then exactly that of the
    modified matrix (up to rounding). Pivots are not checked: ``minor`` tells where a
    factorisation broke down, ``pivots()`` reads D. Raises CholmodError on a failed
    call, CholmodUnavailable when the library is missing.
    """

    def __init__(self, n: int, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                 perm: np.ndarray | None = None, supernodal: bool = False):
        self.n = int(n)
        a = self._lower(indptr, indices, data)
        user = np.ascontiguousarray(amd_order(self.n, indptr, indices) if perm is None else perm, dtype=np.int32)
        if user.size != self.n or not np.array_equal(np.sort(user), np.arange(self.n)):
            raise ValueError(f"perm is not a permutation of 0..{self.n - 1}")
        ok, self.handle = kernels.new_factor(functions(), self.n, *a, user, supernodal)
        if not ok:
            raise CholmodError(f"cholmod_analyze_p or cholmod_factorize failed on a {n}-by-{n} matrix")
        self.perm, self.iperm = self.handle[9], self.handle[4]

    @classmethod
    def adopt(cls, handle: tuple) -> "SlotFactor":
        """The SlotFactor owning a handle made by compiled code (cholmod_kernels.new_factor)."""
        fac = cls.__new__(cls)
        fac.n, fac.handle = handle[4].size, handle
        fac.perm, fac.iperm = handle[9], handle[4]
        return fac

    def _lower(self, indptr, indices, data) -> tuple:
        arrays = (np.ascontiguousarray(indptr, dtype=np.int32), np.ascontiguousarray(indices, dtype=np.int32),
                  np.ascontiguousarray(data, dtype=np.float64))
        if arrays[0].size != self.n + 1:
            raise ValueError(f"indptr has {arrays[0].size} entries for a {self.n}-by-{self.n} matrix")
        return arrays

    @property
    def minor(self) -> int:
        """Column of the permuted matrix where the last factorisation met a non-positive
        pivot (n: none)."""
        return int(kernels.factor_words(self.handle)[kernels._FACTOR_MINOR])

    def pivots(self) -> np.ndarray:
        """D (n,) in slot order."""
        return kernels.pivots(self.handle)

    def fill(self) -> int:
        """Entries of L, its diagonal included."""
        return int(kernels.fill(self.handle))

    def lower_factor(self):
        """(L, D) with L (n, n) unit lower triangular scipy CSC and D (n,), in the
        factor's permuted order: P A P^t = L diag(D) L^t, P the rows self.perm of I."""
        import scipy.sparse as sp

        p, i, x, nz = kernels.factor_arrays(self.handle)
        cols = np.repeat(np.arange(self.n), nz)
        take = np.concatenate([np.arange(p[j], p[j] + nz[j]) for j in range(self.n)]) if self.n else np.zeros(0, int)
        vals = x[take].copy()
        d = x[p[:-1]].copy()
        vals[np.r_[0, np.cumsum(nz)[:-1]]] = 1.0  # unit diagonal of L
        return sp.csc_matrix((vals, (i[take], cols)), shape=(self.n, self.n)), d

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x (n,) with A x = b, b (n,) in slot order."""
        out = np.empty(self.n)
        if not kernels.solve_into(self.handle, np.ascontiguousarray(b, dtype=np.float64), out):
            raise CholmodError("cholmod_solve2 failed")
        return out

    def rowadd(self, k: int, rows: np.ndarray, values: np.ndarray) -> None:
        """Put column k of A into identity slot k: rows (m,) slot indices (k among
        them, for the diagonal), values (m,) the entries A[rows, k]."""
        if not kernels.rowadd(self.handle, int(k), np.asarray(rows, dtype=np.int64),
                              np.asarray(values, dtype=np.float64)):
            raise CholmodError(f"cholmod_rowadd failed at slot {k}")

    def rowdel(self, k: int) -> None:
        """Turn slot k into an identity row and column."""
        if not kernels.rowdel(self.handle, int(k)):
            raise CholmodError(f"cholmod_rowdel failed at slot {k}")

    def close(self) -> None:
        """Free the factor, the solve's work space and the Common (idempotent)."""
        if getattr(self, "handle", None) is not None:
            kernels.free(self.handle)

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: the library may be gone
            pass
