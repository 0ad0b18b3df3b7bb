"""jamflow.bench.staleness: CG preconditioned by a factor of a nearby matrix, the drift of N
along a flow, and the refresh-interval bound (arithmetic on a synthetic curve)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.sparse as sp

from jamflow.bench import staleness as st
from jamflow.bench.measure import saved_state_simulation
from jamflow.linalg.factor import SPDFactor

ROOT = Path(__file__).resolve().parents[1]


def _spd(n: int, seed: int) -> sp.csc_matrix:
    rng = np.random.default_rng(seed)
    t = sp.random(2 * n, n, density=0.05, random_state=rng) + sp.eye(2 * n, n)
    return sp.csc_matrix(t.T @ t)


def test_an_exact_factor_converges_in_one_iteration():
    a = _spd(200, 1)
    rhs = np.random.default_rng(2).normal(size=200)
    its, _, start = st.pcg_iterations(a, SPDFactor(a), rhs, np.zeros(200), 1e-11)
    assert its == 1 and start == 1.0  # a cold start's residual is rhs itself


def test_a_stale_factor_needs_more_iterations_the_more_it_is_off():
    a = _spd(200, 3)
    rhs = np.random.default_rng(4).normal(size=200)
    its = []
    for eps in (1e-6, 1e-2):
        off = sp.csc_matrix(a + eps * sp.diags(np.random.default_rng(5).uniform(size=200)) @ a)
        off = sp.csc_matrix((off + off.T) / 2)
        n_it, rho, _ = st.pcg_iterations(a, SPDFactor(off), rhs, np.zeros(200), 1e-11)
        assert 0 < rho < 1
        its.append(n_it)
    assert 1 < its[0] < its[1]


def test_refresh_bound_adds_factorisations_and_iterations():
    curve = pd.DataFrame({"warm_its": [4, 4, 4, 4, 4]})
    bound = st.refresh_bound(curve, {"factor_ms": 10.0, "solve_ms": 1.0, "product_ms": 0.0}, intervals=(1, 2, 5, 6))
    assert bound.interval.tolist() == [1, 2, 5]  # 6 is beyond the curve
    assert bound.bound_ms.tolist() == pytest.approx([11.0, 5.0 + 2.5, 2.0 + 17.0 / 5])


def test_staleness_curve_on_a_saved_flow():
    sim = saved_state_simulation(str(ROOT / "tests" / "data" / "flow_2d_n1000.npz"))
    sim.step()
    curve = st.staleness_curve(sim, 3)
    assert len(curve) == 3 and (curve.common <= curve["of"]).all()
    assert (curve.drift > 0).all() and (curve.drift < 1e-2).all()  # normals turn a little at every event
    assert (curve.cold_its >= 1).all() and (curve.warm_its <= curve.cold_its + 1).all()
