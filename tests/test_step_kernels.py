"""The step kernels (engine/step_kernels.py) and the compiled refactorisation they rely on
(linalg/factor_kernels.refactorise) against the Python step and SPDFactor: the same
trajectory bit for bit, the same factor, the same offsets and norms."""
import numpy as np
import pytest

from jamflow.core.contact_operator import ContactOperator
from jamflow.core.geometry import Box
from jamflow.engine import step_kernels
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.settings import EngineConfig, LCPTolerances
from jamflow.engine.simulation import (
    KKT_FLOOR_CHECK,
    PROJECTION_AMPLIFICATION,
    PROJECTION_PASSES,
    PROJECTION_SETTLED,
    Simulation,
    projection_tolerances,
    step_settings,
)
from jamflow.engine.step_kernels import StepSettings
from jamflow.linalg import cholmod_kernels as ck
from jamflow.linalg import factor_kernels as fk
from jamflow.linalg.factor import SUPERNODAL_FILL, FactorCache, SPDFactor, spare_slots
from jamflow.linalg.ordering import ContactOrdering
from test_lcp import random_operator


def _run(dim, n, phi, strain, compiled, every=None, config=None):
    """A run to ``strain`` by step() (every None) or by advance(..., every); the steps after
    which advance returned at a resync point."""
    sim = Simulation(*isotropic_packing(dim, n, phi, 3)[:3], config or EngineConfig())
    sim.compiled = compiled
    sim.resync_returns = []
    while sim.strain < strain:
        if every is None:
            sim.step()
        else:
            sim.advance(np.inf, strain, every)
        if sim.at_resync:
            sim.resync_returns.append(sim.steps)
    return sim


def _same_trajectory(a, b):
    assert (a.steps, a.events) == (b.steps, b.events)
    assert np.array_equal(a.x, b.x) and a.strain == b.strain
    assert a.cache.n_factor == b.cache.n_factor and a.cache.pcg_iterations == b.cache.pcg_iterations
    assert a.max_kkt == b.max_kkt and a.max_overlap == b.max_overlap < 1e-9
    assert a.max_gap_closed == b.max_gap_closed and a.projection_passes == b.projection_passes
    assert a.projection_fallbacks == b.projection_fallbacks
    assert np.array_equal(a.active_keys, b.active_keys)


@pytest.mark.parametrize("dim, n, phi, strain", [(3, 64, 0.62, 0.12), (2, 128, 0.80, 0.15)])
def test_compiled_steps_make_the_python_trajectory_bit_for_bit(dim, n, phi, strain):
    fast = _run(dim, n, phi, strain, compiled=True)
    slow = _run(dim, n, phi, strain, compiled=False)
    assert slow.compiled_steps == 0 and fast.compiled_steps > 0.5 * fast.steps  # the others: dense sets
    _same_trajectory(fast, slow)


@pytest.mark.parametrize("every", [7, 50, 10**9])
def test_windows_of_compiled_steps_make_the_step_by_step_trajectory(every):
    config = EngineConfig(resync_steps=37)  # resync points inside windows of 50 (checkpoints are taken there)
    one = _run(3, 64, 0.62, 0.12, compiled=True, config=config)
    windows = _run(3, 64, 0.62, 0.12, compiled=True, every=every, config=config)
    assert windows.compiled_steps == one.compiled_steps
    _same_trajectory(windows, one)
    assert np.array_equal(windows.last.result.forces, one.last.result.forces)
    assert windows.resync_returns == one.resync_returns == list(range(37, one.steps + 1, 37))


def test_windows_run_through_compiled_refactorisations_of_supernodal_factors():
    """3D N = 256 (fill >= SUPERNODAL_FILL per contact): a window hands each factor it makes to
    its next step, in supernodes as the cache would choose after adopting it."""
    one = _run(3, 256, 0.62, 0.03, compiled=True)
    windows = _run(3, 256, 0.62, 0.03, compiled=True, every=10**9)
    assert windows.cache.n_factor >= 3 and windows.cache.fill_per_contact >= SUPERNODAL_FILL
    _same_trajectory(windows, one)


def test_compiled_refactorisations_in_nested_dissection_make_the_python_trajectory_bit_for_bit():
    """3D N = 256 with nested dissection from 128 contacts: the window refactorises those sets
    itself, in the contact ordering's order (the Python step's), and so makes nearly every step."""
    def run(compiled):
        sim = Simulation(*isotropic_packing(3, 256, 0.62, 3)[:3])
        sim.compiled = compiled
        sim.cache.ordering = ContactOrdering(min_contacts=128)
        sim.cache.ordering.pays = True  # used whether or not it pays
        while sim.strain < 0.02:
            sim.step()
        return sim

    fast, slow = run(True), run(False)
    assert fast.cache.ordering.n_dissections == slow.cache.ordering.n_dissections >= 10
    assert slow.compiled_steps == 0 and fast.compiled_steps > 0.95 * fast.steps
    _same_trajectory(fast, slow)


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
    nd = cache.ordering.compiled()  # no nested dissection until it was found to pay: AMD
    ok, h, slot_keys, sorted_keys, sorted_slots, ratio, nd = fk.refactorise(old, cache.state, op.op, idx, keys, spare,
                                                                            1e-12, supernodal, nd)
    assert ok and old[0][ck.ALIVE] == 0  # the old factor freed, once
    cache.adopt(h, slot_keys, sorted_keys, sorted_slots, idx.size, ratio, nd)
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
        assert step_kernels.le_offset(strain, lengths) == Box(lengths, strain).le_offset
    for dim in (2, 3):
        r = rng.normal(size=(4000, dim))
        assert np.array_equal(step_kernels.row_norms(r), np.sqrt(np.einsum("ij,ij->i", r, r)))


def test_step_settings_are_the_configs_settings_by_name():
    lcp = LCPTolerances(force=1.1e-10, rate=1.2e-10, pivot=1.3e-12, max_iter=321, cg_rtol=1.4e-11, cg_atol=1.5e-3,
                        backward=1.6e-8)
    config = EngineConfig(max_strain_step=2.1e-3, max_displacement=2.2e-3, gap_tol=2.3e-9, overlap_tol=2.4e-7,
                          hold_tol=2.5e-9, skin=0.31, resync_steps=1234, lcp=lcp)
    settings = step_settings(config)
    assert isinstance(settings, StepSettings)
    for name in ("gap_tol", "hold_tol", "overlap_tol", "max_strain_step", "max_displacement", "skin", "resync_steps"):
        assert getattr(settings, name) == getattr(config, name)
    for name, of_lcp in (("max_iter", "max_iter"), ("force_tol", "force"), ("rate_tol", "rate"),
                         ("cg_rtol", "cg_rtol"), ("cg_atol", "cg_atol"), ("backward_tol", "backward"),
                         ("pivot", "pivot")):
        assert getattr(settings, name) == getattr(lcp, of_lcp)
    projection = projection_tolerances(config)
    assert (settings.projection_cg_rtol, settings.projection_cg_atol) == (projection.cg_rtol, projection.cg_atol)
    assert (settings.projection_passes, settings.projection_settled, settings.projection_amplification,
            settings.kkt_floor_check) == (PROJECTION_PASSES, PROJECTION_SETTLED, PROJECTION_AMPLIFICATION,
                                          KKT_FLOOR_CHECK)
    assert len(set(settings)) == len(settings)  # every slot its own value: none read from another's
