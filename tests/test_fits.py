import numpy as np
import pandas as pd
import pytest

from jamflow.analysis.fits import (
    errors_in_variables_fit,
    power_law_fit,
    predicted_exponents,
    scaling_fits,
    scaling_window_scans,
    table1,
    window_scan,
)
from jamflow.analysis.synthetic_spectra import crossover_power_law, noisy_power_law


def synthetic_runs(rng, a=-2.85, n_runs=30, per_run=12, noise=0.1, run_noise=0.1):
    """Runs of points y = A_run x^a e^eps; A_run varies between runs (correlated points)."""
    xs, ys, gs = [], [], []
    for g in range(n_runs):
        x = np.geomspace(1e-2, 1.0, per_run) * rng.uniform(0.8, 1.25)
        amp = np.exp(run_noise * rng.normal())
        slope_jitter = 0.05 * rng.normal()  # run-to-run exponent scatter, as in finite systems
        y = amp * x ** (a + slope_jitter) * np.exp(noise * rng.normal(size=per_run))
        xs.append(x), ys.append(y), gs.append(np.full(per_run, g))
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(gs)


def test_exact_power_law_recovered():
    x = np.geomspace(1e-3, 1, 20)
    fit = power_law_fit(x, 3.0 * x**2.69, n_boot=0)
    assert fit.exponent == pytest.approx(2.69, abs=1e-12) and fit.prefactor == pytest.approx(3.0, rel=1e-12)
    w = power_law_fit(x, np.where(x < 0.1, x**1.0, x**3.0), window=(None, 0.05), n_boot=0)
    assert w.exponent == pytest.approx(1.0, abs=1e-12) and w.x_hi <= 0.05 and w.n_points < 20


def test_noisy_fit_recovers_exponent_and_ci_is_narrow():
    rng = np.random.default_rng(1)
    x, y, g = synthetic_runs(rng)
    fit = power_law_fit(x, y, g, n_boot=2000, seed=2)
    assert fit.exponent == pytest.approx(-2.85, abs=0.05)
    assert fit.ci_low < fit.exponent < fit.ci_high  # coverage of the true value: next test
    assert 0.005 < fit.ci_high - fit.ci_low < 0.2
    assert fit.n_groups == 30 and fit.n_points == 360


def test_bootstrap_coverage_close_to_nominal():
    rng = np.random.default_rng(7)
    trials, hits = 200, 0
    for t in range(trials):
        x, y, g = synthetic_runs(rng, n_runs=25, per_run=8)
        fit = power_law_fit(x, y, g, n_boot=400, seed=t)
        hits += fit.ci_low <= -2.85 <= fit.ci_high
    assert 0.88 <= hits / trials <= 0.99


def test_point_bootstrap_would_undercover():
    # resampling points instead of runs ignores the run-to-run scatter: the group CI must be wider
    rng = np.random.default_rng(3)
    x, y, g = synthetic_runs(rng, per_run=30, noise=0.02)
    runs = power_law_fit(x, y, g, seed=1)
    points = power_law_fit(x, y, None, seed=1)
    assert (runs.ci_high - runs.ci_low) > 2 * (points.ci_high - points.ci_low)


def test_table1_rows():
    pred = predicted_exponents(0.18)
    assert pred["f*/p ~ dz^a"] == pytest.approx(0.847, abs=1e-3)
    assert pred["omega_min^2 ~ dz^a"] == pytest.approx(2.695, abs=1e-3)
    x = np.geomspace(1e-2, 1, 10)
    fit = power_law_fit(x, x**-2.8, np.arange(10) % 3, n_boot=50)
    t = table1(0.18, {"eta ~ dz^a": fit}, theta_ci=(0.1, 0.25))
    row = t.set_index("scaling").loc["eta ~ dz^a"]
    assert row.measured == pytest.approx(-2.8) and row.predicted_theta0 == -3.0
    assert row.predicted_lo < row.predicted_theta < row.predicted_hi
    assert np.isnan(t.set_index("scaling").loc["p ~ dz^a"].measured)
    with pytest.raises(ValueError):
        power_law_fit([1.0, -1.0], [1.0, 1.0])


def test_scaling_fits_from_a_pruning_like_table():
    import pandas as pd

    rng = np.random.default_rng(4)
    rows = []
    for state in range(12):
        dz = np.geomspace(1e-3, 0.5, 15)
        p = 2.0 * dz ** -2.85 * np.exp(0.05 * rng.normal(size=15))
        rows.append(pd.DataFrame({"state": state, "delta_z": dz, "p": p, "sigma": 0.12 * p,
                                  "omega_min2": 1 / p, "omega_min": p ** -0.5, "singular": False}))
    rows.append(pd.DataFrame({"state": 0, "delta_z": [0.0], "p": [np.nan], "sigma": [np.nan],
                              "omega_min2": [1e-30], "omega_min": [1e-15], "singular": [True]}))
    fits = scaling_fits(pd.concat(rows), n_boot=200)
    assert fits["p ~ dz^a"].exponent == pytest.approx(-2.85, abs=0.03)
    assert fits["omega_min ~ p^a"].exponent == pytest.approx(-0.5, abs=1e-12)
    assert fits["omega_min^2 ~ dz^a"].exponent == pytest.approx(2.85, abs=0.03)
    assert fits["p ~ dz^a"].n_groups == 12


def test_flow_exponents_by_coordination_definition():
    """Each definition's delta z column is fitted on its own; snapshots without delta z > 0
    under a definition are counted as dropped, never silently."""
    from jamflow.analysis.table1 import coordination_markdown, coordination_sensitivity

    rng = np.random.default_rng(0)
    dz = np.geomspace(0.05, 0.8, 40)
    flow = pd.DataFrame({"state": np.repeat(np.arange(8), 5), "p": dz ** -2.5, "sigma": 0.1 * dz ** -2.5,
                         "omega_min2": dz ** 1.5, "omega_min": dz ** 0.75, "delta_z_d_plus_1": dz,
                         "delta_z_two": 0.5 * dz ** 2, "delta_z_all": dz + 1e-3 * rng.random(40)})
    flow.loc[:4, "delta_z_d_plus_1"] = np.nan  # 5 snapshots emptied by the static rattler removal
    rows = {r["definition"]: r for r in coordination_sensitivity(flow, {}, n_boot=50)}
    assert set(rows) == {"d_plus_1", "two", "all"}  # no delta_z_one column (the flow default): left out
    assert (rows["d_plus_1"]["dropped"], rows["two"]["dropped"], rows["all"]["dropped"]) == (5, 0, 0)
    assert rows["d_plus_1"]["fraction_dropped"] == 5 / 40
    assert rows["d_plus_1"]["p ~ dz^a"] == pytest.approx(-2.5, abs=1e-10)
    assert rows["two"]["p ~ dz^a"] == pytest.approx(-1.25, abs=1e-10)  # p ~ (dz^2)^-1.25
    assert rows["two"]["omega_min^2 ~ dz^a"] == pytest.approx(0.75, abs=1e-10)
    assert rows["all"]["eta ~ dz^a"] == pytest.approx(-2.5, abs=0.05)
    assert "fewer than D + 1, iteratively" in coordination_markdown(list(rows.values()))


def test_coordination_definitions_per_system_size():
    """With two system sizes the sensitivity has pooled rows and one set per size, each fitted
    on that size's snapshots alone."""
    from jamflow.analysis.table1 import coordination_markdown, coordination_sensitivity

    dz = np.geomspace(0.05, 0.8, 40)
    one = pd.DataFrame({"state": np.repeat(np.arange(8), 5), "p": dz ** -2.5, "sigma": 0.1 * dz ** -2.5,
                        "omega_min2": dz ** 1.5, "omega_min": dz ** 0.75, "delta_z_one": dz, "dim": 3, "n": 128})
    two = one.assign(p=dz ** -2.0, sigma=0.1 * dz ** -2.0, state=one.state + 8, n=256)
    two.loc[:9, "delta_z_one"] = np.nan
    rows = {(r["system"], r["definition"]): r for r in coordination_sensitivity(pd.concat([one, two]), {}, n_boot=50)}
    assert set(rows) == {("pooled", "one"), ("D3_N128", "one"), ("D3_N256", "one")}
    assert rows[("D3_N128", "one")]["p ~ dz^a"] == pytest.approx(-2.5, abs=1e-10)
    assert rows[("D3_N256", "one")]["p ~ dz^a"] == pytest.approx(-2.0, abs=1e-10)
    assert (rows[("pooled", "one")]["dropped"], rows[("D3_N256", "one")]["snapshots"]) == (10, 40)
    assert "| D3_N256" in coordination_markdown(list(rows.values()))


def test_table1_says_which_dimensions_it_comes_from():
    from jamflow.analysis.table1 import sources_markdown

    jammed = {"theta_for_table": {"dim": 3}, "D3": {"n_states": 120}}
    only_3d = {"systems": {"constructed": ["D3_N64"], "flow": ["D3_N128"]}}
    text = sources_markdown(only_3d, jammed)
    assert "3D states only" in text and "120 jammed 3D states" in text and "D3_N128" in text
    mixed = {"systems": {"constructed": ["D2_N32", "D3_N64"], "flow": ["D3_N128"]}}
    assert "3D states only" not in sources_markdown(mixed, jammed)
    assert "dimensions D2, D3" in sources_markdown(mixed, jammed)
    assert "made by the exact event-driven engine" in sources_markdown(only_3d, jammed, {})
    stepped = sources_markdown(only_3d, jammed, {"engine": "stepped", "strain_step": 2e-3})
    assert "made by the stepped engine (strain step 0.002" in stepped


# omega_min ~ p^-0.5 with scatter in both logs, at the scenes' sizes: constructed 110 states x 30
# rows, flow 12 runs x 24 snapshots. Total scatter of log y: sqrt(sd_y^2 + sd_group^2).
EQUAL = {"sd_x": 0.18, "sd_y": 0.15, "sd_group": 0.1}  # log y and log x scatter equally (0.18)
RMA_CASE = {"sd_x": 0.3, "sd_y": 0.112, "sd_group": 0.1}  # log y scatters |a| = 0.5 times log x


def eiv_draws(n_draws, n_groups, per_group, method, noise, n_boot=400):
    """(exponent, ci_low, ci_high) of n_draws fits of fresh synthetic sets."""
    out = []
    for d in range(n_draws):
        x, y, g = noisy_power_law(np.random.default_rng(100 + d), n_groups, per_group, slope=-0.5, **noise)
        f = power_law_fit(x, y, g, n_boot=n_boot, seed=d) if method == "ols" else \
            errors_in_variables_fit(x, y, g, method=method, n_boot=n_boot, seed=d)
        out.append((f.exponent, f.ci_low, f.ci_high))
    return np.array(out)


def bias_and_half_width(draws, truth=-0.5):
    return draws[:, 0].mean() - truth, np.mean(draws[:, 2] - draws[:, 1]) / 2


def coverage(draws, truth=-0.5):
    return np.mean((draws[:, 1] <= truth) & (truth <= draws[:, 2]))


def test_eiv_methods_exact_on_a_line():
    x = np.geomspace(1.0, 30.0, 25)
    for method in ("rma", "orthogonal", "inverse"):
        fit = errors_in_variables_fit(x, 2.0 * x**-0.5, np.arange(25) % 5, method=method, n_boot=50)
        assert fit.exponent == pytest.approx(-0.5, abs=1e-12) and fit.prefactor == pytest.approx(2.0, rel=1e-12)
        assert fit.ci_low == pytest.approx(-0.5, abs=1e-9) and fit.n_groups == 5
    with pytest.raises(ValueError, match="method"):
        errors_in_variables_fit(x, x, method="ols")


def test_ols_attenuated_beyond_its_ci_and_orthogonal_recovers_at_constructed_sizes():
    # 50 draws (n_boot 500): OLS -0.4840 (bias +0.016, CI half-width 0.0066, coverage 0.00); orthogonal
    # -0.4997 (bias +0.0003, half-width 0.0070, coverage 0.94); RMA -0.5228 and inverse -0.5646 overshoot.
    ols = eiv_draws(12, 110, 30, "ols", EQUAL)
    orth = eiv_draws(12, 110, 30, "orthogonal", EQUAL)
    bias, half = bias_and_half_width(ols)
    assert bias > half and coverage(ols) < 0.2
    bias, half = bias_and_half_width(orth)
    assert abs(bias) < half and coverage(orth) >= 0.75


def test_orthogonal_covers_at_flow_sizes():
    # 50 draws: orthogonal -0.4978 (half-width 0.022, coverage 0.90); OLS -0.4821 (coverage 0.68)
    orth = eiv_draws(20, 12, 24, "orthogonal", EQUAL)
    bias, half = bias_and_half_width(orth)
    assert abs(bias) < half and coverage(orth) >= 0.75


def test_rma_recovers_when_the_scatter_ratio_is_the_slope():
    # 50 draws at constructed sizes: RMA -0.4995 (half-width 0.0071, coverage 0.96); orthogonal
    # -0.4737 and OLS -0.4584 (coverage 0.00): each method holds only under its own noise ratio
    rma = eiv_draws(12, 110, 30, "rma", RMA_CASE)
    orth = eiv_draws(12, 110, 30, "orthogonal", RMA_CASE)
    bias, half = bias_and_half_width(rma)
    assert abs(bias) < half and coverage(rma) >= 0.75
    bias, half = bias_and_half_width(orth)
    assert bias > half


def test_inverse_recovers_when_y_has_no_scatter():
    # 50 draws: inverse -0.4997 (half-width 0.0025, coverage 0.92), OLS -0.4887 (coverage 0.00)
    inverse = eiv_draws(10, 110, 30, "inverse", {"sd_x": 0.15, "sd_y": 0.0, "sd_group": 0.0})
    bias, half = bias_and_half_width(inverse)
    assert abs(bias) < half and coverage(inverse) >= 0.7


def test_without_x_scatter_ols_and_orthogonal_agree():
    # log y scatter 0.036: 50 draws, OLS -0.5000 and orthogonal -0.5005, half-width 0.0012 (coverage
    # 0.94 / 0.90). With log y scatter 0.18 and none in x the orthogonal fit overshoots instead
    # (-0.5133, coverage 0.04): an errors-in-variables fit is no free lunch.
    quiet = {"sd_x": 0.0, "sd_y": 0.03, "sd_group": 0.02}
    ols = eiv_draws(10, 110, 30, "ols", quiet)
    orth = eiv_draws(10, 110, 30, "orthogonal", quiet)
    for draws in (ols, orth):
        bias, half = bias_and_half_width(draws)
        assert abs(bias) < half
    assert np.all(np.abs(ols[:, 0] - orth[:, 0]) < (ols[:, 2] - ols[:, 1]) / 2)
    noisy_y = eiv_draws(10, 110, 30, "orthogonal", {"sd_x": 0.0, "sd_y": 0.15, "sd_group": 0.1})
    bias, half = bias_and_half_width(noisy_y)
    assert bias < -half


def test_window_scan_finds_the_crossover():
    # pure power law -2.85 below dz = 0.5, -1.5 above, constructed sizes (110 states x 30 rows over dz 0.03-2)
    rng = np.random.default_rng(11)
    x, y, g = crossover_power_law(rng, 110, 30, x_cross=0.5, slope_below=-2.85, slope_above=-1.5)
    scan = window_scan(x, y, g, (0.02, 0.25, 0.5, 1.0, 2.5), n_boot=300).set_index("x_hi_requested")
    assert list(scan.columns) == ["exponent", "ci_low", "ci_high", "x_hi", "n_points", "n_groups"]
    assert np.isnan(scan.loc[0.02, "exponent"]) and scan.loc[0.02, "n_points"] == 0
    for edge in (0.25, 0.5):
        assert scan.loc[edge, "ci_low"] <= -2.85 <= scan.loc[edge, "ci_high"]
        assert scan.loc[edge, "x_hi"] <= edge
    for edge in (1.0, 2.5):  # past the crossover the slope moves toward -1.5, beyond its CI
        assert scan.loc[edge, "ci_low"] > -2.85
    assert scan.loc[2.5, "exponent"] > scan.loc[1.0, "exponent"] > scan.loc[0.5, "exponent"]
    assert scan.loc[2.5, "n_groups"] == 110 and scan.loc[2.5, "n_points"] == 3300


def test_window_scan_with_an_eiv_fit_and_a_lower_edge():
    from functools import partial

    x = np.geomspace(0.01, 1.0, 40)
    scan = window_scan(x, x**-0.5, np.arange(40) % 4, (0.1, 1.0), lower=0.05,
                       fit=partial(errors_in_variables_fit, method="orthogonal"), n_boot=20)
    assert scan.exponent.to_numpy() == pytest.approx([-0.5, -0.5], abs=1e-12)
    assert (scan.n_points < 40).all() and (scan.n_groups == 4).all()
    single = window_scan(x, x, np.zeros(40), (1.0,), n_boot=20)  # one group: no fit, NaN row
    assert np.isnan(single.exponent.iloc[0]) and single.n_groups.iloc[0] == 1


def test_scaling_window_scans_of_a_pruning_like_table():
    import json

    rng = np.random.default_rng(5)
    dz, p, states = crossover_power_law(rng, 20, 15, x_cross=0.5, slope_below=-2.85, slope_above=-1.5)
    table = pd.DataFrame({"state": states, "delta_z": dz, "p": p, "sigma": 0.1 * p, "omega_min2": 1 / p,
                          "omega_min": p**-0.5, "singular": False})
    scans = scaling_window_scans(table, n_boot=100)
    assert set(scans) == {"p ~ dz^a", "eta ~ dz^a", "omega_min^2 ~ dz^a"}
    rows = scans["p ~ dz^a"]
    assert [r["x_hi_requested"] for r in rows] == [0.25, 0.5, 1.0, 2.0]
    assert rows[0]["ci_low"] <= -2.85 <= rows[0]["ci_high"] < rows[-1]["exponent"]
    assert scans["omega_min^2 ~ dz^a"][0]["exponent"] == pytest.approx(-rows[0]["exponent"])
    assert isinstance(rows[0]["n_points"], int) and json.loads(json.dumps(scans)) == scans
