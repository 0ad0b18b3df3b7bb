"""The benchmark machinery (jamflow.bench.measure, jamflow.bench.cli) on tiny inputs.

Nothing here asserts a timing: the engine runs are a few events of N = 16, and
the statistics / scaling checks use synthetic tables with known answers.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jamflow.bench import cli as bcli
from jamflow.bench import measure as bm
from jamflow.pipeline import scenes

ROOT = Path(__file__).resolve().parents[1]
TINY_FLOW = {"dim": 2, "n": 16, "phi": 0.76, "seeds": [1, 2], "transient": 0.01, "window": 0.03, "samples": 3}


def test_relative_errors_against_the_reference_row():
    runs = pd.DataFrame({"sweep": ["a", "a", "a", "a"], "seed": [1, 1, 2, 2], "p": [2.0, 2.5, 4.0, 3.0],
                         "ref": [True, False, False, True]})
    out = bm.relative_errors(runs, ["p"], runs.ref)
    assert out.err_p.tolist() == [0.0, 0.25, 1.0 / 3.0, 0.0]


def test_accuracy_sweep_reference_error_is_exactly_zero():
    runs = bm.accuracy_runs(TINY_FLOW, {"max_displacement": [1e-2, 3e-3]}, "flow", repeats=1, log=lambda m: None)
    assert len(runs) == 4
    ref = runs[runs.reference]
    assert (ref.value == 3e-3).all() and ref.default.all()
    for obs in bm.FLOW_OBSERVABLES:
        assert (ref[f"err_{obs}"] == 0.0).all()
        assert np.isfinite(runs[f"err_{obs}"]).all()
    coarse = runs[~runs.reference]
    assert (coarse.err_p > 0).any(), "a 3x coarser step cap left the mean pressure bit-identical"
    summary = bm.accuracy_summary(runs)
    assert summary.seeds.tolist() == [2, 2]
    assert summary.set_index("value").loc[3e-3, "max_err_p"] == 0.0 == summary.set_index("value").loc[3e-3, "med_err_p"]
    assert summary.cpu_s.gt(0).all()


def test_sweep_settings_reject_unknown_engine_fields():
    assert bm.sweep_settings({"gap_tol": [1e-8, 1e-10, 1e-9]}) == [
        ("gap_tol", 1e-8, False), ("gap_tol", 1e-9, False), ("gap_tol", 1e-10, True)]
    with pytest.raises(ValueError, match="unknown engine setting"):
        bm.sweep_settings({"gap_tolerance": [1e-8, 1e-9]})


def test_solver_comparison_same_trajectory_and_events():
    row = bm.solver_comparison(2, 16, 0.76, 1, warmup=0.01, strain=0.03)
    assert row["events_fresh"] == row["events_reuse"] > 0
    assert row["max_dx"] < 1e-9
    assert row["speedup"] > 0


def test_scaling_point_is_consistent():
    row = bm.scaling_point(2, 16, 0.76, 1, warmup=0.01, strain=0.001, min_events=5, windows=2)
    assert row["windows"] == 2 and row["events"] >= 10 and not row["jammed"]
    assert row["s_per_strain"] == pytest.approx(row["ms_per_event_cpu"] * row["events_per_strain"] / 1e3)
    assert row["warmup"] >= 0.01 and not row["warmup_cut"]


@pytest.mark.parametrize("a2,a3", [(1.37, 2.1), (0.5, 1.0)])
def test_growth_exponent_recovers_a_power_law(a2, a3):
    n = np.array([128, 256, 512, 1000, 2000])
    table = pd.concat([pd.DataFrame({"dim": 2, "n": n, "s_per_strain": 3e-3 * n**a2}),
                       pd.DataFrame({"dim": 3, "n": n, "s_per_strain": 0.2 * n**a3})])
    out = bm.growth_exponents(table, metrics=("s_per_strain",)).set_index("dim")
    assert out.loc[2, "exponent"] == pytest.approx(a2, abs=1e-12)
    assert out.loc[3, "exponent"] == pytest.approx(a3, abs=1e-12)
    assert out.loc[3, "prefactor"] == pytest.approx(0.2, rel=1e-10)
    noisy = table.assign(s_per_strain=table.s_per_strain * np.exp(np.random.default_rng(0).normal(0, 0.05, 10)))
    fit = bm.growth_exponents(noisy, metrics=("s_per_strain",)).set_index("dim").loc[2]
    assert fit.ci_low < a2 < fit.ci_high and fit.ci_high - fit.ci_low < 0.3


def _synthetic_scene_table(n_states: int, seed: int = 1) -> pd.DataFrame:
    """Constructed-configuration-like rows: p ~ dz^-2.85, omega_min^2 ~ dz^2.85, sigma ~ dz^-2.85,
    each state with its own exponent (sd 0.2) and point noise, so the CI shrinks with states."""
    rng = np.random.default_rng(seed)
    dz = np.geomspace(0.05, 1.0, 8)
    rows = []
    for k in range(n_states):
        slope = -2.85 + rng.normal(0, 0.2)
        p = dz**slope * np.exp(rng.normal(0, 0.05, dz.size))
        w2 = dz ** (-slope) * np.exp(rng.normal(0, 0.05, dz.size)) * 1e-2
        rows.append(pd.DataFrame({"state": f"D2_N32_phi0.8/seed{k}", "delta_z": dz, "p": p, "sigma": 0.1 * p,
                                  "omega_min2": w2, "omega_min": np.sqrt(w2), "singular": False}))
    return pd.concat(rows, ignore_index=True)


def test_ci_width_table_shrinks_with_the_number_of_states():
    table = _synthetic_scene_table(48)
    scene = {"fits": {"n_boot": 200, "omega_p_window": [None, None], "p_dz_window": [None, None]}}
    labels, fit = bm.table1_sources(table, pd.DataFrame(), {}, scene)["constructed"]
    assert len(labels) == 48
    sizes = [4, 8, 16, 32]
    fits = bm.subsample_fits(labels, fit, sizes, subsets=12, seed=3)
    widths = bm.ci_width_table(fits)
    assert set(widths.quantity) == {f"constructed: {k}" for k in ("p ~ dz^a", "eta ~ dz^a", "omega_min^2 ~ dz^a",
                                                                   "omega_min ~ p^a")}
    for q, g in widths.groupby("quantity"):
        assert g.n.tolist() == sizes and (g.subsets == 12).all()
        assert np.all(np.diff(g.width_median.to_numpy()) < 0), (q, g.width_median.tolist())
    extra = bm.precision_extrapolation(widths, targets=(0.1,), n_ref=300).set_index("quantity")
    p = extra.loc["constructed: p ~ dz^a"]
    assert -0.8 < p.free_slope < -0.3
    assert p.c_sqrt_n / math.sqrt(p["n_for_width_0.1"]) <= 0.1 < p.c_sqrt_n / math.sqrt(p["n_for_width_0.1"] - 1)


def test_precision_extrapolation_of_an_exact_inverse_square_root():
    widths = pd.DataFrame({"quantity": "q", "n": [4, 16, 64], "width_median": 0.8 / np.sqrt([4, 16, 64])})
    row = bm.precision_extrapolation(widths, targets=(0.05,), n_ref=100).iloc[0]
    assert row.c_sqrt_n == pytest.approx(0.8) and row.free_slope == pytest.approx(-0.5)
    assert row.width_at_100 == pytest.approx(0.08) and row["n_for_width_0.05"] == 256
    assert bm.size_grid(2, n_min=3) == [] and bm.size_grid(40, 3, 4) == [3, 7, 17, 40]


def test_shipped_config_validates_and_a_bad_key_is_one_line(tmp_path):
    cfg = bcli.load_config(ROOT / "config" / "benchmarks.yaml", ROOT)
    assert len(bcli.scaling_points(cfg)) == 10 and cfg["statistics"]["subsets"] >= 1
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config" / "benchmarks.yaml").read_text().replace("  min_events:", "  min_event:"))
    with pytest.raises(scenes.ConfigError) as err:
        bcli.load_config(bad, ROOT)
    msg = str(err.value)
    assert "\n" not in msg and "min_event" in msg and "scaling" in msg and "allowed" in msg


def test_scaling_cli_writes_every_file_atomically(tmp_path):
    from jamflow.core.table_files import write_csv

    points = []
    for n in (32, 64, 128):
        row = {"dim": 2, "n": n, "phi": 0.8, "warmup": 0.01, "warmup_cut": False, "strain": 0.01, "events": 10 * n,
               "events_per_strain": 1e3 * n, "ms_per_event_cpu": 0.01 * n, "s_per_strain": 1e-2 * n * n,
               "solve_share": 0.9, "window_cut": False}
        points.append(str(write_csv(tmp_path / f"D2_N{n}.csv", pd.DataFrame([row]), {"table": "scaling point"})))
    stem = tmp_path / "out" / "scaling"
    from jamflow.cli import main

    rc = main(["bench", "--config", str(ROOT / "config" / "benchmarks.yaml"), "report", "scaling", "--in", *points,
               "--out", str(stem)])
    assert rc == 0
    names = sorted(p.name for p in stem.parent.iterdir())
    # a table of another kind (or any CSV) is refused in one line, before anything is drawn
    other = write_csv(tmp_path / "other.csv", pd.DataFrame({"a": [1]}), {})
    assert main(["bench", "report", "accuracy", "--in", str(other), "--out", str(tmp_path / "r")]) == 2
    assert names == ["scaling.csv", "scaling.exponents.csv", "scaling.md", "scaling.pdf", "scaling.png"]
    expo = pd.read_csv(stem.parent / "scaling.exponents.csv", comment="#").set_index("metric")
    assert expo.loc["s_per_strain", "exponent"] == pytest.approx(2.0)
    assert "| s_per_strain" in (stem.parent / "scaling.md").read_text()


def test_event_cost_floor_counts_the_cache_work():
    r = bm.event_cost_floor(str(ROOT / "tests" / "data" / "flow_2d_n1000.npz"), window=0.002, repeats=1)
    assert r["events"] > 0 and r["method"] == "cholmod"
    # every CG start takes at least one iteration; events change contacts (row additions, deletions)
    assert r["pcg_iterations_per_event"] >= r["n_pcg_per_event"] > 0
    assert r["n_rowadd_per_event"] > 0 and r["n_rowdel_per_event"] > 0
    # per-event counts of whole numbers over the window's events
    for key in ("pcg_iterations", "n_pcg", "n_rowadd", "n_rowdel", "n_factor"):
        count = r[f"{key}_per_event"] * r["events"]
        assert count == pytest.approx(round(count))
    # an event ends a step; every step selects and searches: the floor is the sum of its parts
    assert r["steps_per_event"] >= 1 and min(r["ms_separations"], r["ms_selection"], r["ms_collision_search"]) > 0
    parts = ("cg", "row_changes", "factorisations", "separations", "selections", "collision_search")
    assert r["floor_ms"] == pytest.approx(sum(r[f"ms_{k}_per_event"] for k in parts))
    assert r["ms_selections_per_event"] >= r["ms_selection"]


def test_event_cost_floor_refuses_a_window_without_events():
    with pytest.raises(ValueError, match="no event"):
        bm.event_cost_floor(str(ROOT / "tests" / "data" / "flow_2d_n1000.npz"), window=0.0, repeats=1)
