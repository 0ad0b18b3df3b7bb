"""The CHOLMOD binding: a factor kept current by row additions and deletions equals the
factor of the modified matrix, and a missing library is one clear line."""
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

from jamflow.core.errors import CholmodUnavailable
from jamflow.linalg import cholmod
from jamflow.linalg.cholmod import SlotFactor


def _spd(n: int, seed: int) -> sp.csc_matrix:
    """A sparse SPD matrix B B^t + I/2 shaped like a contact operator (a few entries a column)."""
    b = sp.random(n, 3 * n, density=4.0 / n, random_state=seed, format="csc")
    return (b @ b.T + 0.5 * sp.identity(n)).tocsc()


def _slots(a: sp.csc_matrix, on: np.ndarray) -> sp.csc_matrix:
    """a on the slots ``on``, identity rows and columns elsewhere."""
    keep = sp.diags(on.astype(float))
    return (keep @ a @ keep + sp.diags((~on).astype(float))).tocsc()


def _lower(m: sp.csc_matrix):
    low = sp.tril(m).tocsc()
    low.sort_indices()
    return low.indptr, low.indices, low.data


@pytest.mark.parametrize("supernodal, given", [(False, False), (True, False), (True, True)])
def test_factor_after_random_row_changes_is_that_of_the_changed_matrix(supernodal, given):
    rng = np.random.default_rng(3)
    n = 240
    a = _spd(n, 1)
    on = rng.random(n) < 0.6
    perm = rng.permutation(n) if given else None
    fac = SlotFactor(n, *_lower(_slots(a, on)), perm=perm, supernodal=supernodal)
    np.testing.assert_array_equal(np.sort(fac.perm), np.arange(n))
    for _ in range(300):
        k = int(rng.integers(n))
        if on[k]:
            fac.rowdel(k)
            on[k] = False
        else:
            on[k] = True
            col = _slots(a, on)[:, k]
            fac.rowadd(k, col.indices, col.data)
    m = _slots(a, on)
    L, d = fac.lower_factor()
    P = sp.identity(n, format="csc")[fac.perm]
    rebuilt = (L @ sp.diags(d) @ L.T - P @ m @ P.T).toarray()
    assert np.abs(rebuilt).max() <= 1e-12 * np.abs(m).max()
    fresh = SlotFactor(n, *_lower(m), perm=fac.perm)
    b = rng.standard_normal(n)
    x, y = fac.solve(b), fresh.solve(b)
    assert np.linalg.norm(x - y) <= 1e-12 * np.linalg.norm(y)
    assert np.linalg.norm(m @ x - b) <= 1e-13 * np.linalg.norm(b)
    np.testing.assert_allclose(fac.pivots()[~on], 1.0)  # deleted slots are identity rows
    assert fac.minor == n


def test_rowadd_into_an_identity_slot_of_a_2x2_matrix_is_exact():
    a = np.array([[2.0, 1.0], [1.0, 3.0]])
    fac = SlotFactor(2, *_lower(_slots(sp.csc_matrix(a), np.array([True, False]))))
    fac.rowadd(1, [0, 1], [1.0, 3.0])
    L, d = fac.lower_factor()
    P = np.eye(2)[fac.perm]
    np.testing.assert_allclose((L @ np.diag(d) @ L.T), P @ a @ P.T, rtol=1e-15)
    np.testing.assert_allclose(fac.solve(np.array([1.0, 0.0])), np.linalg.solve(a, [1.0, 0.0]), rtol=1e-15)


def test_the_bundled_library_is_cholmod_3():
    assert cholmod.version()[0] == 3


def test_a_bad_order_is_refused():
    a = _spd(20, 2)
    with pytest.raises(ValueError, match="not a permutation"):
        SlotFactor(20, *_lower(a), perm=np.zeros(20, dtype=int))


def test_missing_library_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("JAMFLOW_CHOLMOD", str(tmp_path / "libcholmod.so"))
    cholmod.library.cache_clear()
    try:
        with pytest.raises(CholmodUnavailable, match="is not a file"):
            cholmod.library()
    finally:
        monkeypatch.delenv("JAMFLOW_CHOLMOD")
        cholmod.library.cache_clear()


def test_missing_library_ends_a_command_with_one_error_line(tmp_path):
    state = tmp_path / "none.h5"
    env = {"JAMFLOW_CHOLMOD": str(tmp_path / "gone.so"), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-m", "jamflow", "shear-jam", "--dim", "3", "--n", "300", "--phi", "0.55",
                          "--seed", "1", "--min-strain", "0", "--max-strain", "0.01", "--out", str(state)],
                         capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jamflow: error:") and "gone.so" in lines[0]


def test_supernodes_postorder_the_order_and_partition_it():
    from jamflow.linalg.cholmod import supernodes
    a = _spd(200, 5)
    perm = np.random.default_rng(1).permutation(200)
    order, starts = supernodes(200, *_lower(a)[:2], perm)
    assert np.array_equal(np.sort(order), np.arange(200))
    assert starts[0] == 0 and starts[-1] == 200 and np.all(np.diff(starts) > 0)
    # a postorder of the elimination tree leaves the fill of the given order
    assert SlotFactor(200, *_lower(a), perm=order).fill() == SlotFactor(200, *_lower(a), perm=perm).fill()
