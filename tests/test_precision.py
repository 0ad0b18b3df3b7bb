"""Numerical stress of N = T^t T: float64 (sparse, dense) against the longdouble QR reference on
analytic and engineered near-singular networks, and the refusal past prune.COND_MAX_FLOAT64."""
import numpy as np
import pandas as pd
import pytest

from jamflow.analysis.prune import COND_MAX_FLOAT64, analyze_operator, prune_state
from jamflow.bench import precision as P
from jamflow.cli import main
from jamflow.core.network import build_network
from synthetic import open_chain, soft_packing


def _net(state, **labels):
    net = build_network(state.positions, state.pairs, state.box)
    return P.Net(net.T().tocsc(), net.dist, net.gamma, net.box.volume, state.dim, dict(labels, family="chain"))


def test_longdouble_qr_solves_normal_equations():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(9, 6))
    R = P.householder_r(A.astype(P.LD))
    assert np.allclose(np.abs(np.diag(R)), np.abs(np.diag(np.linalg.qr(A)[1])), rtol=1e-13)
    b = rng.normal(size=6)
    x = P.normal_solve(R, b.astype(P.LD))
    assert x.dtype == P.LD
    assert np.allclose(np.asarray(x, float), np.linalg.solve(A.T @ A, b), rtol=1e-12)
    with pytest.raises(ValueError, match="rows"):
        P.householder_r(A.T)


def test_open_chain_all_methods_agree_with_the_analytic_answer():
    n, angle = 40, np.pi / 5
    state = open_chain(n, angle)
    row = P.compare(_net(state))
    k = np.arange(1, n)
    f = -np.cos(angle) * np.sin(angle) * k * (n - k) / 2
    p_exact = f.sum() / (2 * state.box.volume)
    lam_exact = 2 - 2 * np.cos(np.pi / n)
    assert row["p_ref"] == pytest.approx(p_exact, rel=1e-14)
    assert row["omega_min2_ref"] == pytest.approx(lam_exact, rel=1e-14)
    for key in ("err_p_sparse", "err_p_deflated", "err_p_dense", "err_omega_min2_sparse", "err_omega_min2_dense"):
        assert row[key] < 1e-11, key
    assert row["agree"] and not row["flagged"]
    assert row["cond"] == pytest.approx((2 - 2 * np.cos((n - 1) * np.pi / n)) / lam_exact, rel=0.1)


@pytest.fixture(scope="module")
def ring():
    deltas = 10.0 ** -np.arange(1.0, 10.5, 0.5)
    return pd.DataFrame([P.compare(P.ring_network(d)) for d in deltas])


def test_ring_condition_number_scales_as_inverse_delta_squared(ring):
    slope = np.polyfit(np.log(ring.delta), np.log(ring.omega_min2_ref), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.01)
    slope = np.polyfit(np.log(ring.delta), np.log(ring.p_ref), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.01)
    assert (ring.p_ref > 0).all()


def test_float64_agrees_below_the_refusal_threshold_and_fails_far_above(ring):
    below = ring[ring.cond < COND_MAX_FLOAT64]
    assert len(below) >= 8 and below.agree.all() and (below.err_p_dense < 1e-5).all()
    far = ring[ring.cond > 1e14]
    assert len(far) >= 3 and (far.err_p_sparse > 1e-3).all() and (far.err_p_dense > 1e-3).all()
    # the deflated p and the Rayleigh omega_min^2 stay accurate (error ~ eps sqrt(cond))
    factored = ring[np.isfinite(ring.p_deflated)]  # SuperLU finds N exactly singular at a few deltas
    assert len(factored) >= 15 and (factored.err_p_deflated < 1e-5).all()
    assert (ring.err_omega_min2_sparse < 1e-5).all()
    summary = P.summarize(ring)
    # the refusal threshold sits below the measured breakdown (1e-6 at cond_at_tol)
    assert COND_MAX_FLOAT64 <= summary["cond_at_tol"] < 1e13
    assert summary["cond_first_disagree"] > COND_MAX_FLOAT64


@pytest.mark.parametrize("delta, refused", [(1e-3, False), (1e-5, True), (1e-7, True)])
def test_prune_refuses_p_past_the_threshold(delta, refused):
    net = P.ring_network(delta)
    rec, _ = analyze_operator(net.T, net.r, net.gamma, net.volume, net.dim)
    assert rec["float64_unreliable"] == refused
    assert np.isnan(rec["p"]) == refused and np.isnan(rec["mu"]) == refused
    ref = P.reference(net.T, net.r, net.gamma, net.volume, net.dim)
    if not refused:
        assert rec["p"] == pytest.approx(ref["p_ref"], rel=1e-8)
    if not rec["singular"]:
        assert rec["p_deflated"] == pytest.approx(ref["p_ref"], rel=1e-6)


def test_pruned_table_carries_the_flag_and_m0_is_singular():
    state = soft_packing(32, 2, 0.86, seed=2)
    df = prune_state(state, [0, 10, 20, 30])
    assert "float64_unreliable" in df.columns
    ok = df[~df.float64_unreliable & ~df.singular]
    assert len(ok) and np.isfinite(ok.p).all()
    assert df.p[df.float64_unreliable].isna().all()


def test_m_ladder():
    assert P.m_ladder(20) == [0, 1, 2, 4, 8, 16]
    assert P.m_ladder(2) == [0, 1]


def test_cli_precision_bad_system_is_one_line(tmp_path, capsys):
    # a malformed --system is an argument error, an odd N a physical one: both one line, status 2
    assert main(["precision", "--system", "2,32", "--seeds", "1", "--out", str(tmp_path / "a.csv"),
                 "--md", str(tmp_path / "a.md")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jamflow: error: precision: argument --system")
    assert main(["precision", "--system", "2,33,0.8", "--seeds", "1", "--out", str(tmp_path / "a.csv"),
                 "--md", str(tmp_path / "a.md")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jamflow: error:") and "even" in err
    assert list(tmp_path.iterdir()) == []
