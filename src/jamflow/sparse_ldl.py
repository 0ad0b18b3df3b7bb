"""Supernodal sparse L D L^t factorisation of a symmetric positive definite
matrix in a given elimination order, straight into the ``LDLFactor`` layout of
``jamflow.ldl`` (no pivoting: it reports failure at a non-positive pivot, and
the caller then falls back to SuperLU).

Symbolic phase: elimination tree of the permuted matrix, its postorder (which
makes every supernode a run of consecutive columns), the row structure of each
column of L by merging its children's, and the supernodes (a column joins the
previous one when it is its parent and has one row less below the diagonal).
Numeric phase: left-looking over supernodes. Each supernode's dense block
(diagonal block, then the shared rows below) receives its columns of A and the
updates of every earlier supernode with rows in it (linked lists, as in CHOLMOD),
then a dense L D L^t of its columns. All dense work runs on 2D views, which LLVM
vectorises.

At 3D N = 1000 (ND order, 2300 rows, 165k entries of L) it takes ~8 ms
numeric plus ~2.5 ms symbolic, against ~12 ms for SuperLU's gstrf alone and
~19 ms for the whole SuperLU path of ``lcp.SPDFactor`` (factor, its L and U
extracted, converted to supernodes), measured back to back on one core
(``benchmarks/factorisation.py`` in a slower hour: 10.9 against 26.3 ms).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .ldl import FAST, LDLFactor, block_layout


@nb.njit(cache=True)
def _inverse(perm):
    inv = np.empty(perm.size, dtype=np.int64)
    for k in range(perm.size):
        inv[perm[k]] = k
    return inv


@nb.njit(cache=True)
def _etree(indptr, indices, perm):
    """Parent (n,) of each column of P A P^t in its elimination tree (-1: a root),
    from the full symmetric pattern of A (CSC) and perm[k] = row of A at position k."""
    n = perm.size
    inv = _inverse(perm)
    parent = np.full(n, -1, dtype=np.int64)
    ancestor = np.full(n, -1, dtype=np.int64)  # path-compressed
    for j in range(n):
        for t in range(indptr[perm[j]], indptr[perm[j] + 1]):
            i = inv[indices[t]]
            while i != -1 and i < j:
                up = ancestor[i]
                ancestor[i] = j
                if up == -1:
                    parent[i] = j
                i = up
    return parent


@nb.njit(cache=True)
def _children(parent):
    """Linked lists (head (n,), next (n,)) of each node's children, in increasing order."""
    n = parent.size
    head = np.full(n, -1, dtype=np.int64)
    nxt = np.full(n, -1, dtype=np.int64)
    for j in range(n - 1, -1, -1):
        if parent[j] != -1:
            nxt[j] = head[parent[j]]
            head[parent[j]] = j
    return head, nxt


@nb.njit(cache=True)
def _postorder(parent):
    """post (n,): the nodes in a depth-first postorder of the forest."""
    n = parent.size
    head, nxt = _children(parent)
    post = np.empty(n, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    k = 0
    for root in range(n):
        if parent[root] != -1:
            continue
        top = 0
        stack[0] = root
        while top >= 0:
            node = stack[top]
            child = head[node]
            if child == -1:
                top -= 1
                post[k] = node
                k += 1
            else:
                head[node] = nxt[child]
                top += 1
                stack[top] = child
    return post


@nb.njit(cache=True)
def _relabel(parent, post):
    """The tree in postorder labels (position k holds node post[k])."""
    inv = _inverse(post)
    out = np.empty(parent.size, dtype=np.int64)
    for k in range(parent.size):
        p = parent[post[k]]
        out[k] = -1 if p == -1 else inv[p]
    return out


@nb.njit(cache=True)
def _permuted_lower(indptr, indices, data, perm):
    """Lower triangle (rows >= column) of P A P^t as CSC arrays, rows unsorted."""
    n = perm.size
    inv = _inverse(perm)
    ptr = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        for t in range(indptr[j], indptr[j + 1]):
            if inv[indices[t]] >= inv[j]:
                ptr[inv[j] + 1] += 1
    for j in range(n):
        ptr[j + 1] += ptr[j]
    fill = ptr[:-1].copy()
    rows = np.empty(ptr[n], dtype=np.int64)
    vals = np.empty(ptr[n])
    for j in range(n):
        for t in range(indptr[j], indptr[j + 1]):
            i, c = inv[indices[t]], inv[j]
            if i >= c:
                rows[fill[c]] = i
                vals[fill[c]] = data[t]
                fill[c] += 1
    return ptr, rows, vals


@nb.njit(cache=True)
def _structure(lower_ptr, lower_rows, parent):
    """Rows below the diagonal of every column of L (flat, ptr (n+1,)): its rows
    in A and those of its children (postordered tree: children come first)."""
    n = parent.size
    head, nxt = _children(parent)
    cap = 4 * lower_ptr[n] + n
    flat = np.empty(cap, dtype=np.int64)
    ptr = np.zeros(n + 1, dtype=np.int64)
    mark = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        u = ptr[j]
        if u + n > cap:  # a column has fewer than n rows
            cap = 2 * cap + n
            grown = np.empty(cap, dtype=np.int64)
            grown[:u] = flat[:u]
            flat = grown
        mark[j] = j
        u = _gather_new(lower_rows, lower_ptr[j], lower_ptr[j + 1], mark, j, flat, u)
        child = head[j]
        while child != -1:
            u = _gather_new(flat, ptr[child], ptr[child + 1], mark, j, flat, u)
            child = nxt[child]
        ptr[j + 1] = u
    return ptr, flat


@nb.njit(cache=True, inline="always")
def _gather_new(src, lo, hi, mark, j, out, u):
    """Append to out (from position u) the rows src[lo:hi] not yet marked for
    column j, marking them; returns the new end."""
    for t in range(lo, hi):
        i = src[t]
        if mark[i] != j:
            mark[i] = j
            out[u] = i
            u += 1
    return u


@nb.njit(cache=True)
def _supernode_starts(parent, col_ptr):
    """First columns (ns,) of the supernodes and the rows below the diagonal of
    each column (n,): column j joins j - 1 when it is its parent and has one row
    less below the diagonal."""
    n = parent.size
    count = np.empty(n, dtype=np.int64)
    for j in range(n):
        count[j] = col_ptr[j + 1] - col_ptr[j]
    starts = np.empty(n, dtype=np.int64)
    ns = 0
    for j in range(n):
        if not (j > 0 and parent[j - 1] == j and count[j - 1] == count[j] + 1):
            starts[ns] = j
            ns += 1
    return starts[:ns], count


@nb.njit(cache=True)
def _shared_rows(first, row_ptr, col_ptr, col_rows):
    """rows (sorted within each supernode): the rows below each supernode, those of
    its last column. Sorted by two transpositions (supernode -> row -> supernode),
    linear in their number: 0.16 against 1.3 ms for a sort per supernode at 3D N = 1000."""
    ns, n = first.size - 1, col_ptr.size - 1
    by_row_ptr = np.zeros(n + 1, dtype=np.int64)  # supernodes below which each row lies
    for s in range(ns):
        last = first[s + 1] - 1
        for t in range(col_ptr[last], col_ptr[last + 1]):
            by_row_ptr[col_rows[t] + 1] += 1
    for i in range(n):
        by_row_ptr[i + 1] += by_row_ptr[i]
    fill = by_row_ptr[:-1].copy()
    by_row = np.empty(by_row_ptr[n], dtype=np.int64)
    for s in range(ns):
        last = first[s + 1] - 1
        for t in range(col_ptr[last], col_ptr[last + 1]):
            i = col_rows[t]
            by_row[fill[i]] = s
            fill[i] += 1
    rows = np.empty(row_ptr[-1], dtype=np.int64)
    next_slot = row_ptr[:-1].copy()
    for i in range(n):  # rows in increasing order: each supernode receives its rows sorted
        for t in range(by_row_ptr[i], by_row_ptr[i + 1]):
            s = by_row[t]
            rows[next_slot[s]] = i
            next_slot[s] += 1
    return rows


@nb.njit(cache=True, fastmath=FAST)
def _numeric(lower_ptr, lower_rows, lower_vals, first, row_ptr, rows, val_ptr):
    """(vals, D (n,), ok) of L D L^t on the supernodal structure; ok is False at
    a pivot that is not positive (the matrix is not numerically positive definite)."""
    ns = first.size - 1
    n = first[ns]
    vals = np.zeros(val_ptr[ns])
    d = np.empty(n)
    super_of = np.empty(n, dtype=np.int64)
    widest = 1
    for s in range(ns):
        super_of[first[s]:first[s + 1]] = s
        widest = max(widest, first[s + 1] - first[s])
    slot = np.empty(n, dtype=np.int64)  # row of each matrix row in the current block
    pending = np.full(ns, -1, dtype=np.int64)  # head of the list of supernodes updating s next
    next_pending = np.full(ns, -1, dtype=np.int64)
    done = np.zeros(ns, dtype=np.int64)  # rows of a supernode already used for updates
    scaled = np.empty(widest * widest)
    pivot_row = np.empty(widest)
    for s in range(ns):
        c0, c1 = first[s], first[s + 1]
        width, below = c1 - c0, row_ptr[s + 1] - row_ptr[s]
        block = vals[val_ptr[s]:val_ptr[s + 1]].reshape(width + below, width)
        for k in range(width):
            slot[c0 + k] = k
        for r in range(below):
            slot[rows[row_ptr[s] + r]] = width + r
        for j in range(c0, c1):
            for t in range(lower_ptr[j], lower_ptr[j + 1]):
                block[slot[lower_rows[t]], j - c0] += lower_vals[t]
        u = pending[s]
        while u != -1:  # update by supernode u: its rows in [c0, c1) times its rows >= c0
            after = next_pending[u]
            base, end = row_ptr[u], row_ptr[u + 1]
            p0 = base + done[u]
            p1 = p0
            while p1 < end and rows[p1] < c1:
                p1 += 1
            wu, u0 = first[u + 1] - first[u], first[u]
            ublock = vals[val_ptr[u]:val_ptr[u + 1]].reshape(wu + end - base, wu)
            m = p1 - p0
            cols = scaled[:m * wu].reshape(m, wu)  # L_u on the rows in [c0, c1), times D_u
            for q in range(m):
                for k in range(wu):
                    cols[q, k] = ublock[wu + p0 - base + q, k] * d[u0 + k]
            for p in range(p0, end):
                target = block[slot[rows[p]]]
                lrow = ublock[wu + p - base]
                for q in range(min(m, p - p0 + 1)):  # lower triangle only
                    col = cols[q]
                    acc = 0.0
                    for k in range(wu):
                        acc += lrow[k] * col[k]
                    target[rows[p0 + q] - c0] -= acc
            done[u] = p1 - base
            if p1 < end:
                nxt = super_of[rows[p1]]
                next_pending[u] = pending[nxt]
                pending[nxt] = u
            u = after
        for k in range(width):  # dense L D L^t of the supernode's columns
            rowk = block[k]
            pivot = rowk[k]
            for q in range(k):
                pivot_row[q] = rowk[q] * d[c0 + q]
                pivot -= rowk[q] * pivot_row[q]
            if not pivot > 0.0:
                return vals, d, False
            d[c0 + k] = pivot
            for i in range(k + 1, width + below):
                rowi = block[i]
                acc = rowi[k]
                for q in range(k):
                    acc -= rowi[q] * pivot_row[q]
                rowi[k] = acc / pivot
            rowk[k] = 0.0  # the unit diagonal is implicit
        if below > 0:
            nxt = super_of[rows[row_ptr[s]]]
            next_pending[s] = pending[nxt]
            pending[nxt] = s
    return vals, d, True


def factorise(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
              order: np.ndarray) -> tuple[LDLFactor, np.ndarray] | None:
    """L D L^t of the symmetric matrix A given as CSC arrays of its full pattern
    (n, n), eliminated in ``order`` (n,) (then postordered). Returns (the
    LDLFactor, column counts of L (n,), diagonal included), or None when a
    pivot is not positive (A not numerically positive definite).

    Both triangles must be stored, with a symmetric pattern: the compiled phases
    do not check it, and a one-sided pattern gives a wrong factor (and writes out
    of bounds). Stored zeros are part of the pattern (they cost fill)."""
    order = np.ascontiguousarray(order, dtype=np.int64)
    if order.size != indptr.size - 1 or not np.array_equal(np.sort(order), np.arange(order.size)):
        raise ValueError(f"the elimination order must be a permutation of 0..{indptr.size - 2}")
    parent = _etree(indptr, indices, order)
    post = _postorder(parent)
    perm = order[post]
    parent = _relabel(parent, post)
    lower_ptr, lower_rows, lower_vals = _permuted_lower(indptr, indices, data, perm)
    col_ptr, col_rows = _structure(lower_ptr, lower_rows, parent)
    starts, count = _supernode_starts(parent, col_ptr)
    # called from Python, not from a compiled function: numba's cache does not see
    # changes to compiled callees in another module
    first, row_ptr, val_ptr = block_layout(starts, count)
    rows = _shared_rows(first, row_ptr, col_ptr, col_rows)
    vals, d, ok = _numeric(lower_ptr, lower_rows, lower_vals, first, row_ptr, rows, val_ptr)
    if not ok:
        return None
    return LDLFactor(first, row_ptr, rows, val_ptr, vals, 1.0 / d, perm), count + 1
