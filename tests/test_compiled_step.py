"""The compiled step (engine/compiled_step.py) and the compiled refactorisation it relies on
(linalg/factor_kernels.refactorise) against the Python step and SPDFactor: the same
trajectory bit for bit, the same factor, the same offsets and norms."""
import numpy as np
import pytest

from jamflow.core.contact_operator import ContactOperator
from jamflow.core.geometry import Box
from jamflow.engine import compiled_step
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.simulation import Simulation
from jamflow.linalg import cholmod_kernels as ck
from jamflow.linalg import factor_kernels as fk
from jamflow.linalg.factor import FactorCache, SPDFactor, spare_slots
from test_lcp import random_operator


def _run(dim, n, phi, strain, compiled):
    sim = Simulation(*isotropic_packing(dim, n, phi, 3)[:3])
    sim.compiled = compiled
    calls = {"done": 0}
    original = compiled_step.step

    def counting(*args):
        out = original(*args)
        calls["done"] += out[0] == compiled_step.DONE
        return out

    compiled_step.step = counting
    try:
        while sim.strain < strain:
            sim.step()
    finally:
        compiled_step.step = original
    return sim, calls["done"]


@pytest.mark.parametrize("dim, n, phi, strain", [(3, 64, 0.62, 0.12), (2, 128, 0.80, 0.15)])
def test_compiled_steps_make_the_python_trajectory_bit_for_bit(dim, n, phi, strain):
    fast, done = _run(dim, n, phi, strain, compiled=True)
    slow, none = _run(dim, n, phi, strain, compiled=False)
    assert none == 0 and done > 0.5 * fast.steps  # most steps compiled (the others: dense sets)
    assert (fast.steps, fast.events) == (slow.steps, slow.events)
    assert np.array_equal(fast.x, slow.x) and fast.strain == slow.strain
    assert fast.cache.n_factor == slow.cache.n_factor and fast.cache.pcg_iterations == slow.cache.pcg_iterations
    assert fast.max_kkt == slow.max_kkt and fast.max_overlap == slow.max_overlap < 1e-9
    assert np.array_equal(fast.active_keys, slow.active_keys)


@pytest.mark.parametrize("supernodal", [False, True])
def test_compiled_refactorisation_is_the_factor_spdfactor_makes(supernodal):
    pairs, normals = random_operator(n_contacts=240, n=90, dim=3, seed=7)
    op = ContactOperator.through_T(pairs, normals, 90)
    idx = np.arange(3, 240, dtype=np.int64)
    keys = pairs[idx, 0] * 90 + pairs[idx, 1]
    spare = spare_slots(idx.size)
    reference = SPDFactor(op.matrix()[idx][:, idx].tocsc(), spare=spare, supernodal=supernodal)
    cache = FactorCache()
    cache.store(np.arange(idx.size), SPDFactor(op.matrix()[idx][:, idx].tocsc(), spare=spare))  # an old factor
    old = cache.factor.slots.handle
    ok, h, slot_keys, sorted_keys, sorted_slots, ratio = fk.refactorise(old, cache.state, op.op, idx, keys, spare,
                                                                        1e-12, supernodal)
    assert ok and old[0][ck.ALIVE] == 0  # the old factor freed, once
    cache.adopt(h, slot_keys, sorted_keys, sorted_slots, idx.size, ratio)
    made = cache.factor
    for got, want in zip(made.slots.lower_factor(), reference.slots.lower_factor()):
        got, want = (got.toarray(), want.toarray()) if hasattr(got, "toarray") else (got, want)
        assert np.array_equal(got, want)
    assert np.array_equal(made.slots.perm, reference.slots.perm) and made.fill == reference.fill
    assert ratio == reference.pivot_ratio and made.n == idx.size and made.spare == spare
    assert np.array_equal(slot_keys[:idx.size], keys) and (slot_keys[idx.size:] == -1).all()
    dense = op.matrix()[idx][:, idx].toarray()
    assert np.allclose(made.matrix.toarray(), dense, rtol=0, atol=1e-12)  # L D L^t, the matrix to rounding
    cache.factor.slots.close()
    assert made.slots.handle[0][ck.ALIVE] == 0


def test_compiled_offsets_and_norms_are_numpys_bit_for_bit():
    rng = np.random.default_rng(2)
    lengths = np.array([5.7, 5.7, 5.7])
    for strain in np.concatenate([rng.normal(scale=20.0, size=500), [0.0, -0.0, 1.0, -3.0]]):
        assert compiled_step.le_offset(strain, lengths) == Box(lengths, strain).le_offset
    for dim in (2, 3):
        r = rng.normal(size=(4000, dim))
        assert np.array_equal(compiled_step.row_norms(r), np.sqrt(np.einsum("ij,ij->i", r, r)))
