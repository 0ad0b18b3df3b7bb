"""Contact-force LCP and the factorisation cache, on operators from real contact networks."""
import numpy as np
import pytest
import scipy.sparse as sp

from jamflow.core.errors import LCPError
from jamflow.core.network import contact_operator
from jamflow.engine.contact_forces import (
    LCPTolerances,
    backward_residual,
    restrict,
    solve_contact_forces,
)
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.simulation import EngineConfig, Simulation
from jamflow.linalg.factor import FactorCache
from jamflow.linalg.factor_kernels import FILL0
from jamflow.linalg.ordering import ContactOrdering


def random_operator(n_contacts=120, n=60, dim=2, seed=0):
    rng = np.random.default_rng(seed)
    pairs = set()
    while len(pairs) < n_contacts:
        i, j = sorted(rng.choice(n, 2, replace=False))
        pairs.add((i, j))
    pairs = np.array(sorted(pairs))
    normals = rng.normal(size=(len(pairs), dim))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return pairs, normals


def test_cache_follows_changed_sets_by_row_changes_and_solves_exactly():
    # sets above DENSE_LIMIT: the cache runs CG on sparse sets only
    n = 300
    pairs, normals = random_operator(n_contacts=500, n=n, dim=2)
    N = contact_operator(pairs, normals, n)
    keys = pairs[:, 0] * n + pairs[:, 1]
    rng = np.random.default_rng(1)
    ref = np.sort(rng.choice(len(pairs), 320, replace=False))
    cache = FactorCache(max_changes=40, fill_growth=10.0)
    cache.store(keys[ref], cache.factorise(restrict(N, ref), keys[ref]))
    # current set: 10 reference contacts removed, 12 others added
    cur = np.sort(np.concatenate([ref[10:], np.setdiff1d(np.arange(len(pairs)), ref)[:12]]))
    M = restrict(N, cur)
    dense_M = M.toarray()
    if np.linalg.eigvalsh(dense_M)[0] < 1e-8:
        pytest.skip("random set happens to be singular")
    b = rng.normal(size=cur.size)
    x = cache.solve(M, b, keys[cur], 1e-12)
    assert x is not None
    assert np.linalg.norm(dense_M @ x - b) <= 1e-11 * np.linalg.norm(b)
    # one row deletion per removed contact, one addition per new one: the factor is then that of
    # the current set, and CG converges in one step (the rest is rounding)
    assert (cache.n_rowdel, cache.n_rowadd) == (10, 12)
    assert cache.pcg_iterations <= 2
    assert sorted(cache.slot_keys[cache.slot_keys >= 0]) == sorted(keys[cur])
    # back to the reference set: the same contacts change again
    x = cache.solve(restrict(N, ref), b[:ref.size], keys[ref], 1e-12)
    assert np.linalg.norm(restrict(N, ref) @ x - b[:ref.size]) <= 1e-11 * np.linalg.norm(b[:ref.size])
    assert (cache.n_rowdel, cache.n_rowadd) == (22, 22)
    # the structure deleted rows leave behind counts towards the fill bound
    assert cache.factor.slots.fill() > cache.state[FILL0] and not cache.stale
    cache.fill_growth = 1.0
    cache.solve(restrict(N, cur), b, keys[cur], 1e-12)
    assert cache.stale and cache.solve(restrict(N, cur), b, keys[cur], 1e-12) is None
    cache.store(keys[ref], cache.factorise(restrict(N, ref), keys[ref]))
    # more changes than max_changes are refactorised; so is a dense set (at most DENSE_LIMIT contacts)
    far = np.setdiff1d(np.arange(len(pairs)), ref)[:41]
    assert cache.solve(restrict(N, np.union1d(ref, far)), rng.normal(size=ref.size + 41), keys[np.union1d(ref, far)],
                       1e-12) is None
    small = cur[:150]
    assert cache.solve(restrict(N, small), b[:150], keys[small], 1e-12) is None


def test_cache_refuses_a_contact_that_makes_the_set_singular():
    # a contact whose row is a combination of the set's (here: a copy of one already in it) leaves
    # a zero pivot after its row addition: the cache hands the set back for an exact analysis
    n = 300
    pairs, normals = random_operator(n_contacts=400, n=n, dim=2, seed=7)
    keys = pairs[:, 0] * n + pairs[:, 1]
    twin_pairs = np.concatenate([pairs, pairs[:1]])
    twin_normals = np.concatenate([normals, normals[:1]])
    twin_keys = np.concatenate([keys, [10**9]])
    N = contact_operator(twin_pairs, twin_normals, n)
    N.sum_duplicates()  # the two copies share both particles: their coupling is one entry
    ref = np.arange(400)
    cache = FactorCache()
    cache.store(keys, cache.factorise(restrict(N, ref), keys))
    every = np.arange(401)
    assert cache.solve(restrict(N, every), np.ones(401), twin_keys, 1e-12) is None
    assert cache.stale and cache.solve(restrict(N, every), np.ones(401), twin_keys, 1e-12) is None


def test_cache_solve_stops_at_the_absolute_residual():
    n = 300
    pairs, normals = random_operator(n_contacts=500, n=n, dim=2, seed=2)
    keys = pairs[:, 0] * n + pairs[:, 1]
    ref = np.arange(0, 500, 2)
    cache = FactorCache(refresh_after=50)  # a 2 % turn of every normal needs more than the default
    cache.store(keys[ref], cache.factorise(restrict(contact_operator(pairs, normals, n), ref), keys[ref]))
    # the same set with its normals turned a little: the stale factor is no longer exact
    rng = np.random.default_rng(3)
    moved = normals + 0.02 * rng.normal(size=normals.shape)
    moved /= np.linalg.norm(moved, axis=1)[:, None]
    M = restrict(contact_operator(pairs, moved, n), ref)
    b = rng.normal(size=ref.size)
    tight = cache.solve(M, b, keys[ref], 1e-12)
    tight_iterations = cache.pcg_iterations
    atol = 1e-3 * np.linalg.norm(b)
    loose = cache.solve(M, b, keys[ref], 1e-12, atol=atol)
    assert np.linalg.norm(M @ tight - b) <= 1e-12 * np.linalg.norm(b)
    assert np.linalg.norm(M @ loose - b) <= atol
    assert 0 < cache.pcg_iterations - tight_iterations < tight_iterations
    # a right-hand side already below atol needs no solve: the answer is 0
    assert not cache.solve(M, 1e-3 * atol * b / np.linalg.norm(b), keys[ref], 1e-12, atol=atol).any()

def test_pair_lcp_and_kkt():
    # one contact: N = 2, f = -gamma/2 when gamma < 0, f = 0 when gamma > 0
    N = np.array([[2.0]])
    res = solve_contact_forces(N, np.array([-0.3]))
    assert res.forces[0] == pytest.approx(0.15) and not res.jammed
    res = solve_contact_forces(N, np.array([0.3]))
    assert res.forces[0] == 0.0 and res.rates[0] == pytest.approx(0.3)


def test_backward_residual_by_hand_and_independent_of_conditioning():
    # N = diag(2, 1e-12), g = (-1, -1e-12): exact f = (0.5, 1); max(|N||f|) + max|g| = 1 + 1
    N = np.diag([2.0, 1e-12])
    g = np.array([-1.0, -1e-12])
    on = np.ones(2, dtype=bool)
    f = np.array([0.5 * (1 + 1e-6), 1.0])  # a relative error 1e-6 on the stiff contact
    w = N @ f + g
    expected = 1e-6 / (1 + 1e-6 + 1)
    assert backward_residual(N, g, f, w, on) == pytest.approx(expected, rel=1e-9)
    assert backward_residual(sp.csc_matrix(N), g, f, w, on) == pytest.approx(expected, rel=1e-9)
    assert backward_residual(N, g, f, w, np.array([False, True])) == 0.0
    # the same relative error on the soft contact is a tiny change of the problem
    f = np.array([0.5, 1.0 + 1e-6])
    assert backward_residual(N, g, f, N @ f + g, on) == pytest.approx(1e-18 / 2, rel=1e-6)
    # an ill-conditioned SPD matrix (cond ~1e12) solved by Cholesky: max_fw grows with the
    # conditioning, the backward error stays at rounding
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(80, 80)))
    M = (q * np.logspace(0, -12, 80)) @ q.T
    M = 0.5 * (M + M.T)
    gg = -rng.uniform(0.5, 1.0, 80)
    ff = np.linalg.solve(M, -gg)
    ww = M @ ff + gg
    assert np.abs(ff * ww).max() / (np.abs(ff).max() * np.abs(gg).max()) > 1e-8  # max_fw: ~1e-5 here
    assert backward_residual(M, gg, ff, ww, np.ones(80, dtype=bool)) < 1e-13


def test_a_force_solve_beyond_the_backward_tolerance_raises():
    # a CG answer left at a relative residual of 1e-5 (a loose or broken reused factor) must not
    # pass as forces: the second solve runs on the first one's factor with every normal turned
    n = 300
    pairs, normals = random_operator(n_contacts=400, n=n, dim=2, seed=5)
    keys = pairs[:, 0] * n + pairs[:, 1]
    cache = FactorCache()
    tol = LCPTolerances(cg_rtol=1e-5)
    for turn in (0.0, 0.01):
        moved = normals + turn * np.random.default_rng(7).normal(size=normals.shape)
        moved /= np.linalg.norm(moved, axis=1)[:, None]
        N = contact_operator(pairs, moved, n)
        g = -(N @ np.random.default_rng(6).uniform(1.0, 2.0, 400))  # solved by positive forces
        if turn == 0.0:
            good = solve_contact_forces(N, g, np.ones(400, dtype=bool), tol, keys=keys, cache=cache)
            assert good.kkt["backward"] < 1e-12  # a fresh factorisation
        else:
            with pytest.raises(LCPError, match="backward error"):
                solve_contact_forces(N, g, np.ones(400, dtype=bool), tol, keys=keys, cache=cache)
    assert cache.n_pcg == 1


def test_redundant_contacts_keep_unique_velocities():
    # two identical columns (the same contact twice): N singular, consistent g -> one is dropped
    N = np.array([[2.0, 2.0], [2.0, 2.0]])
    res = solve_contact_forces(N, np.array([-0.4, -0.4]), warm=np.array([True, True]))
    assert not res.jammed and res.kkt["n_redundant"] == 1
    assert res.forces.sum() == pytest.approx(0.2)
    assert res.kkt["min_w"] >= -1e-12


def test_self_stress_resisting_shear_is_jammed():
    # two columns with T f = 0 for f = (1, 1): N = [[2, -2], [-2, 2]], g pushes both to close
    N = np.array([[2.0, -2.0], [-2.0, 2.0]])
    res = solve_contact_forces(N, np.array([-0.5, -0.5]), warm=np.array([True, True]))
    assert res.jammed
    assert np.allclose(res.null_vector, [2**-0.5, 2**-0.5])


def test_factor_reuse_does_not_change_the_trajectory():
    x, radii, box, _ = isotropic_packing(2, 32, 0.8, seed=4)
    finals = []
    for reuse in (True, False):
        sim = Simulation(x, radii, box, EngineConfig(reuse_factor=reuse))
        while sim.strain < 0.1:
            sim.step(0.1)
        finals.append((sim.x.copy(), sim.events))
    assert finals[0][1] == finals[1][1]
    assert np.abs(finals[0][0] - finals[1][0]).max() < 1e-8


def test_warm_start_far_from_the_solution_is_shed_completely():
    # gaps g >= 0 with every contact warm: the solution is f = 0, reached by dropping the whole
    # warm set one contact at a time (a 2D N = 256 projection fallback needed 500+ such changes)
    pairs, normals = random_operator(n_contacts=600, n=300)
    N = contact_operator(pairs, normals, 300)
    g = np.random.default_rng(2).uniform(0.0, 1e-7, size=len(pairs))
    res = solve_contact_forces(N, g, warm=np.ones(len(pairs), dtype=bool))
    assert not res.jammed
    assert np.all(res.forces == 0.0) and not res.active.any()
    assert np.allclose(res.rates, g)


def test_projection_lcp_that_used_to_cycle_converges():
    # a gap projection of a 2D N = 256 flow at phi = 0.831 (449 held contacts, 2 free): admitting
    # free contact 437 made the set singular with a self-stress only its own release removed, so it
    # was admitted and dropped until the change limit (LCPError at strain 1.08 of the flow run)
    from pathlib import Path

    from jamflow.engine.contact_forces import CYCLE_TOGGLES
    d = np.load(Path(__file__).parent / "data" / "lcp_cycle_2d_n256.npz")
    N = sp.csc_matrix((d["data"], d["indices"], d["indptr"]), shape=tuple(d["shape"]))
    for cache in (None, FactorCache()):
        res = solve_contact_forces(N, d["g"], d["warm"], LCPTolerances(cg_rtol=1e-4, backward=np.inf), fixed=d["fixed"],
                                   keys=d["keys"], cache=cache)
        assert res.kkt["iterations"] <= 4 * CYCLE_TOGGLES + 1
        if res.jammed:
            # N has a two-dimensional null space here, and which self-stress the factor's rounding
            # finds first decides the path: one that only held contacts carry is the verdict on
            # which the engine releases them (Simulation._project); only the cache path takes it
            assert cache is not None and res.kkt["n_excluded"] == 0
            continue
        # released 2 CYCLE_TOGGLES times (re-admitted in between), then left out
        assert res.kkt["n_excluded"] == 1 and not res.active[437]
        assert res.kkt["min_w"] < 0  # the residual of the left-out contact is reported, not hidden
        assert np.all(res.forces[~d["fixed"]] >= 0)


def test_force_solve_never_excludes():
    # without equalities the anti-cycling rule only switches to exact, least-index choices
    pairs, normals = random_operator(n_contacts=150, n=60)
    N = contact_operator(pairs, normals, 60)
    g = np.random.default_rng(3).normal(size=len(pairs))
    res = solve_contact_forces(N, g, warm=np.ones(len(pairs), dtype=bool))
    assert res.kkt["n_excluded"] == 0
    assert res.jammed or res.kkt["min_w"] >= -1e-10


def test_numerically_singular_force_set_releases_along_its_self_stress():
    # a force solve of a 2D N = 256 flow at phi = 0.831 (seed 2, strain 0.786; 483 closed contacts):
    # admitting contact 101 (w = -2.9e-6) made N_AA singular to rounding (pivot ratio 3e-15, lowest
    # eigenvalue 1.7e-17) with |T s| = 1e-8, above tol.null. The old solve then used the LU solution,
    # whose sign is rounding, released 101 and re-admitted it until LCPError. A numerically singular
    # set is now left along s by a ratio test from the feasible iterate.
    from pathlib import Path

    from jamflow.core.network import apply_T
    d = np.load(Path(__file__).parent / "data" / "lcp_singular_force_2d_n256.npz")
    pairs, normals, n = d["pairs"], d["n_vec"], int(d["n"])
    N = contact_operator(pairs, normals, n, dense=False)
    nd_cache = FactorCache()  # nested dissection at any size: the singular set in CHOLMOD with a given order
    nd_cache.ordering, nd_cache.ordering.pays = ContactOrdering(min_contacts=1), True
    velocities = []
    for cache, guess in ((None, None), (FactorCache(), d["guess"]), (nd_cache, d["guess"])):
        res = solve_contact_forces(N, d["g"], d["warm"], LCPTolerances(),
                                   apply_T=lambda f: apply_T(pairs, normals, f, n),
                                   keys=d["keys"], cache=cache, guess=guess)
        assert not res.jammed and res.kkt["n_excluded"] == 0
        assert res.kkt["min_f"] >= -1e-10 and res.kkt["min_w"] >= -1e-10 and res.kkt["max_fw"] <= 1e-10
        assert res.kkt["iterations"] < 100
        velocities.append(apply_T(pairs, normals, res.forces, n))
    assert nd_cache.factor.method == "cholmod" and nd_cache.ordering.n_dissections >= 1
    for v in velocities[1:]:  # the velocities are unique even where the forces are not
        assert np.abs(v - velocities[0]).max() <= 1e-8 * np.abs(velocities[0]).max()


def test_energy_never_increases_along_the_active_set_iteration():
    # the iterate stays feasible and 1/2 |T f|^2 + g.f is monotone (ratio test): record it at every
    # set change of a solve warm-started from a random half of the contacts
    import sys

    import jamflow.engine.contact_forces as lcp
    pairs, normals = random_operator(n_contacts=110, n=60)
    N = contact_operator(pairs, normals, 60)
    rng = np.random.default_rng(5)
    g = rng.normal(size=len(pairs))
    warm = rng.random(len(pairs)) < 0.5
    guess = rng.uniform(0.0, 1.0, size=len(pairs))
    energies = []
    original = lcp.restrict

    def spy(matrix, idx):  # called once per set change, from inside the solve
        caller = sys._getframe(1).f_locals
        f, active = caller["f"], caller["active"]
        assert np.all(f[~active] == 0.0) and f.min() >= 0.0
        energies.append(0.5 * f @ (N @ f) + g @ f)
        return original(matrix, idx)

    lcp.restrict = spy
    try:
        res = solve_contact_forces(N, g, warm, guess=guess)
    finally:
        lcp.restrict = original
    assert len(energies) > 5 and energies[-1] < energies[0]  # the iterate moves (not reset to zero)
    assert np.all(np.diff(energies) <= 1e-12 * np.abs(energies).max())
    assert res.jammed or res.kkt["min_w"] >= -1e-10


def test_spare_slots_are_interleaved_and_a_joining_contact_goes_after_its_neighbours():
    from jamflow.linalg.factor import interleave_spares, spare_slots
    order = np.random.default_rng(0).permutation(2400)
    perm = interleave_spares(order, spare_slots(2400))
    assert np.array_equal(np.sort(perm), np.arange(2400 + 150)) and np.array_equal(perm[perm < 2400], order)
    spare_positions = np.flatnonzero(perm >= 2400)
    assert np.diff(spare_positions).max() == 17  # one spare after every 16 contacts
    # a contact joining the factor takes the first free slot after the last of its neighbours
    n = 300
    pairs, normals = random_operator(n_contacts=500, n=n, dim=2, seed=4)
    N = contact_operator(pairs, normals, n)
    keys = pairs[:, 0] * n + pairs[:, 1]
    ref = np.arange(1, 500)  # all but contact 0
    cache = FactorCache()
    cache.store(keys[ref], cache.factorise(restrict(N, ref), keys[ref]))
    every = np.arange(500)
    assert cache.solve(restrict(N, every), np.ones(500), keys, 1e-12) is not None
    slots = cache.factor.slots
    slot_of = {int(k): s for s, k in enumerate(cache.slot_keys) if k >= 0}
    new_pos = slots.iperm[slot_of[int(keys[0])]]
    neighbours = restrict(N, every)[:, 0].indices
    neighbour_pos = [slots.iperm[slot_of[int(keys[b])]] for b in neighbours if b != 0]
    assert new_pos > max(neighbour_pos)
    free_between = [p for p in range(max(neighbour_pos) + 1, new_pos) if cache.slot_keys[slots.perm[p]] < 0]
    assert free_between == []
    assert cache.refusals()["too many changes"] == 0


def test_the_cache_says_why_its_factor_went_stale():
    n = 300
    pairs, normals = random_operator(n_contacts=500, n=n, dim=2, seed=2)
    keys = pairs[:, 0] * n + pairs[:, 1]
    ref = np.arange(0, 500, 2)
    cache = FactorCache(refresh_after=1)
    cache.store(keys[ref], cache.factorise(restrict(contact_operator(pairs, normals, n), ref), keys[ref]))
    moved = normals + 0.02 * np.random.default_rng(3).normal(size=normals.shape)
    moved /= np.linalg.norm(moved, axis=1)[:, None]
    M = restrict(contact_operator(pairs, moved, n), ref)
    assert cache.solve(M, np.ones(ref.size), keys[ref], 1e-12) is not None  # more than one iteration
    assert cache.stale and cache.refusals()["CG iterations"] == 1
    assert cache.solve(M, np.ones(ref.size), keys[ref], 1e-12) is None


def test_kkt_residuals_match_the_numpy_definition():
    """The compiled cleanup and KKT residuals of an LCP result give what the NumPy expressions
    give, NaN and infinities included (a NaN must reach the result, never vanish)."""
    from jamflow.engine.contact_forces import _kkt_residuals, _tolerated

    def reference(f, w, g, fixed):
        min_f = float(f[~fixed].min()) if (~fixed).any() else 0.0
        keep = (f > 0) | fixed
        changed = bool(f[~keep].any())
        f = np.where(keep, f, 0.0)
        gmax = float(np.abs(g).max()) if g.size else 0.0
        fmax = float(f.max()) if f.size else 0.0
        gs, fs = (gmax if gmax > 0 else 1.0), (fmax if fmax > 0 else 1.0)
        with np.errstate(invalid="ignore"):
            fw = float(np.abs(f[~fixed] * w[~fixed]).max()) / (fs * gs) if (~fixed).any() else 0.0
        return f, changed, (min_f / fs, float(w.min()) / gs if w.size else 0.0, fw)

    rng = np.random.default_rng(3)
    for _ in range(2000):
        n = int(rng.integers(0, 6))
        f, w, g = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        fixed = rng.random(n) < 0.3
        for arr in (f, w, g):
            if n and rng.random() < 0.3:
                arr[rng.integers(n)] = rng.choice([np.nan, 0.0, np.inf, -np.inf])
        want_f, want_changed, want = reference(f.copy(), w, g, fixed)
        got_f, got_changed, min_free = _tolerated(f.copy(), fixed)
        got = _kkt_residuals(got_f, w, g, fixed, min_free)
        assert np.array_equal(got_f, want_f, equal_nan=True) and got_changed == want_changed
        assert np.allclose(got, want, rtol=0, atol=0, equal_nan=True), (f, w, g, fixed)


def test_inexact_cycling_turns_to_exact_solves_before_blands_rule():
    """A gap projection of a 3D N = 512 shear-jam run at phi 0.636 (1,432 closed contacts, 707
    overlapping): its CG solves made contacts cycle at once, and Bland's rule, taken from
    there, had not finished in 3,364 changes (LCPError, 2 of 3 runs of a scan). Exact solves with
    the most-violated rule come first now; the solve ends with the KKT conditions met."""
    from dataclasses import replace
    from pathlib import Path

    from jamflow.core.contact_operator import ContactOperator
    from jamflow.engine.settings import EngineConfig

    d = np.load(Path(__file__).parent / "data" / "lcp_bland_3d_n512.npz")
    cfg = EngineConfig()
    tol = replace(cfg.lcp, cg_rtol=1e-4, backward=np.inf, cg_atol=0.05 * cfg.gap_tol)  # Simulation's projection
    N = ContactOperator.through_T(d["pairs"], d["normals"], 512)
    h = d["h"]
    res = solve_contact_forces(N, h, h < 0, tol, keys=d["keys"], cache=FactorCache())
    assert not res.jammed and res.kkt["n_excluded"] == 0
    assert res.kkt["iterations"] < tol.max_iter + 2 * h.size
    w = N @ res.forces + h
    scale = np.abs(h).max()
    assert res.forces.min() >= 0
    assert w[~res.active].min() >= -1e-10 * scale
    assert np.abs(w[res.active]).max() <= 1e-6 * scale  # the projection's CG tolerance, not 1e-10
