"""delta from omega* ~ p^-delta on synthetic spectra whose onset is known, at the
constructed scene's sample sizes (110 states x 5 delta z, 5 log-spaced pressure bins,
200 modes per spectrum, the 40-bin grid of config/scenes/large.yaml)."""
import numpy as np
import pytest

from jamflow.analysis.spectra import (
    binned_dos,
    delta_threshold_scan,
    dos_bootstrap,
    log_grid,
    onset_fit,
    onsets_by_bin,
    plateau_onset,
)
from jamflow.analysis.synthetic_spectra import constructed_pressures, plateau_onset_truth, plateau_spectra
from jamflow.pipeline.aggregate import pressure_edges

EDGES = log_grid(1e-3, 3.0, 40)
OLD_RANGE = (0.3, 1.5)  # the earlier fixed reference range


def constructed_scene(seed, sharpness=4.0, sd_state=0.3, n_boot=200):
    rng = np.random.default_rng(seed)
    p, states = constructed_pressures(rng, sd_state=sd_state)
    spectra = plateau_spectra(rng, p, sharpness=sharpness)
    p_edges = pressure_edges(p, 5)
    table = binned_dos(spectra, p, p_edges, EDGES)
    boot = dos_bootstrap(spectra, p, p_edges, EDGES, groups=states, n_boot=n_boot, seed=seed) if n_boot else None
    return table, boot


def test_delta_unbiased_within_its_ci_at_constructed_sizes():
    # measured over 50 draws (n_boot 500, threshold 0.5): mean 0.3483, bias -0.0017, sd 0.0066, CI
    # half-width 0.0140, coverage 0.94 (thresholds 0.3-0.7: bias -0.002 to -0.005, coverage 0.92-0.96);
    # 10 draws with sd_state 0.6 (pressure bins mixing delta z values): bias -0.0002, half-width 0.016.
    # Limitation: with a slow approach to the plateau (sharpness 2, D ~ omega^2 below omega*) the
    # level from the upper half of the spectrum stays below the asymptote at low p: 50 draws at
    # sd_state 0.6, bias -0.026 (half-width 0.028, coverage 0.52) at threshold 0.5, drifting from
    # -0.022 (0.3) to -0.042 (0.7): a delta that moves with the threshold flags this.
    fits = [onset_fit(*constructed_scene(seed)) for seed in range(6)]
    delta = np.array([-f.exponent for f in fits])
    half = np.array([(f.ci_high - f.ci_low) / 2 for f in fits])
    covered = [f.ci_low <= -0.35 <= f.ci_high for f in fits]
    assert abs(delta.mean() - 0.35) < half.mean()
    assert sum(covered) >= 5
    assert all(f.n_points == 5 and f.n_groups == 110 and f.n_boot == 200 for f in fits)


def test_onsets_follow_the_moving_plateau_and_the_fixed_range_does_not():
    for sharpness, sd_state in ((4.0, 0.3), (2.0, 0.6)):
        table, _ = constructed_scene(0, sharpness, sd_state, n_boot=0)
        new = onsets_by_bin(table)
        old = onsets_by_bin(table, plateau_range=OLD_RANGE)
        truth = plateau_onset_truth(new.p_mean, sharpness=sharpness)
        assert np.all(np.abs(new.omega_star / truth - 1) < 0.12)
        moved = truth > OLD_RANGE[0]  # the two low-pressure bins: omega* inside the fixed range
        assert moved.sum() == 2
        off = old.omega_star[moved] / truth[moved] - 1
        assert np.all(np.isnan(off) | (np.abs(off) > 0.2))  # no onset found, or 28 % low (sharpness 2)
    # delta, old rule, 50 draws: sharpness 4 (sd_state 0.3) bias -0.002 but half-width 0.035 on the 3
    # bins left (new rule: 0.014 on 5); sharpness 2 (sd_state 0.6) bias -0.035, half-width 0.072.


def test_threshold_scan_on_shared_resamples():
    table, boot = constructed_scene(0)
    scan = delta_threshold_scan(table, boot=boot)
    assert list(scan.frac) == [0.3, 0.4, 0.5, 0.6, 0.7] and (scan.n_bins == 5).all()
    # the onset at any fraction scales as p^-delta here: delta is the same at every threshold
    assert ((scan.ci_low <= 0.35) & (0.35 <= scan.ci_high)).all()
    assert scan.delta.std() < 0.01
    no_ci = delta_threshold_scan(table, fracs=(0.5,))
    assert no_ci.delta.iloc[0] == scan.delta.iloc[2] and np.isnan(no_ci.ci_low.iloc[0])


def test_bootstrap_curves_centre_on_the_table():
    table, boot = constructed_scene(1, n_boot=300)
    assert boot.dos.shape == (300, 5, 40) and list(boot.p_bins) == sorted(table.p_bin.unique())
    mean = np.nanmean(boot.dos, axis=0).ravel()
    assert mean == pytest.approx(table.dos.to_numpy(), rel=0.05, abs=0.01)  # plateau ~ 0.4
    assert np.nanmean(boot.p_mean, axis=0) == pytest.approx(table.groupby("p_bin").p_mean.first(), rel=0.03)


def test_plateau_onset_on_a_stack_of_curves():
    omega = np.sqrt(EDGES[:-1] * EDGES[1:])
    step = np.where(omega > 0.1, 1.0, 0.0)
    curves = np.stack([step, np.roll(step, 5), np.zeros_like(step)])
    onsets = plateau_onset(omega, curves)
    assert onsets.shape == (3,) and np.isnan(onsets[2])
    assert onsets[:2] == pytest.approx([plateau_onset(omega, c) for c in curves[:2]])
    assert 0.09 < onsets[0] < 0.13 and onsets[1] > 1.5 * onsets[0]


def test_dos_table_reports_delta_its_ci_and_the_threshold_scan(tmp_path):
    import json

    import h5py

    from jamflow.core.table_files import write_json
    from jamflow.pipeline.aggregate import dos_table

    rng = np.random.default_rng(3)
    p, states = constructed_pressures(rng, n_states=40)
    spectra = plateau_spectra(rng, p)
    paths = []
    for s in range(40):  # one file per state, its five delta z spectra inside
        path = tmp_path / f"state{s}.h5"
        with h5py.File(path, "w") as h5:
            for k in np.flatnonzero(states == s):
                h5.create_dataset(f"spectra/{k}", data=spectra[k]).attrs["p"] = p[k]
            h5.create_dataset("spectra/singular", data=spectra[0]).attrs.update(p=1.0, singular=True)
        paths.append(path)
    cfg = {"spectra": {"delta": 0.35, "p_bins": 5, "omega_grid": {"lo": 1e-3, "hi": 3.0, "n_bins": 40}},
           "fits": {"n_boot": 200}}
    table, stats = dos_table(paths, cfg)
    assert stats["n_configs"] == 200 and len(stats["onsets"]["omega_star"]) == 5
    lo, hi = stats["delta_ci"]
    assert lo < 0.35 < hi and lo < stats["delta"] < hi and hi - lo < 0.08
    assert stats["delta_fit"].n_groups == 40 and stats["delta_fit"].exponent == -stats["delta"]
    scan = stats["delta_threshold_scan"]
    assert [r["frac"] for r in scan] == [0.3, 0.4, 0.5, 0.6, 0.7] and scan[2]["delta"] == stats["delta"]
    written = json.loads(write_json(tmp_path / "dos.json", stats).read_text())
    assert written["delta_fit"]["n_boot"] == 200 and written["delta_threshold_scan"] == scan
