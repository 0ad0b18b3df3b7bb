"""Engine: analytic two- and three-particle cases, invariants along runs, jamming."""
import math

import numpy as np
import pytest

from jamflow.cli import main
from jamflow.core.errors import PackingError
from jamflow.core.geometry import Box, max_overlap, separations, wrap
from jamflow.core.network import build_network
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.protocols import sample_flow, shear_to_jam
from jamflow.engine.simulation import EngineConfig, Simulation, warm_sparse_solves


def pair_simulation():
    # r = x1 - x0 = (-1.99, 0.6): under affine shear r_x = -1.99 + 0.6 t, contact (|r| = 1) at t = 1.19 / 0.6
    box = Box(np.array([10.0, 10.0]), 0.0)
    x = np.array([[5.0, 5.0], [3.01, 5.6]])
    return Simulation(x, np.array([0.5, 0.5]), box, EngineConfig(max_displacement=1e-4))


def test_two_spheres_contact_force_and_separation():
    sim = pair_simulation()
    while sim.events == 0:
        sim.step()
    t_contact = 1.19 / 0.6
    assert sim.strain == pytest.approx(t_contact, abs=1e-12)
    pairs, r, res = sim.forces()
    assert pairs.tolist() == [[0, 1]]
    gamma = r[0, 0] * r[0, 1] / np.linalg.norm(r[0])
    assert gamma == pytest.approx(-0.48, abs=1e-9)
    assert res.forces[0] == pytest.approx(-gamma / 2, rel=1e-12)  # N = 2 for one contact
    # rolling contact: theta' = -sin^2(theta), so cot(theta) = cot(theta0) + t; it opens at theta = 90 deg
    cot0 = -0.8 / 0.6
    separated_at = None
    while sim.strain < 4.0:
        info = sim.step(4.0)
        if info.n_active == 1 and sim.strain < 3.2:
            theta = math.atan2(1.0, cot0 + (sim.strain - t_contact - info.dt))
            assert info.p * 2 * 100 == pytest.approx(-math.cos(theta) * math.sin(theta) / 2, abs=2e-3)
        if info.n_active == 0 and separated_at is None and sim.strain > t_contact + 0.1:
            separated_at = sim.strain
    assert separated_at == pytest.approx(t_contact + 4.0 / 3.0, abs=2e-3)
    assert sim.max_overlap < 1e-12


def test_three_particle_chain_forces():
    # a straight chain 0-1-2 at angle 30 deg: N = [[2, -1], [-1, 2]], equal gamma -> f = -gamma on both
    box = Box(np.array([12.0, 12.0]), 0.0)
    n = np.array([math.cos(math.radians(150)), math.sin(math.radians(150))])
    x = np.array([[6.0, 6.0], [6.0, 6.0], [6.0, 6.0]]) + np.outer([0, 1, 2], n)
    sim = Simulation(x, np.full(3, 0.5), box)
    pairs, r, res = sim.forces()
    assert pairs.tolist() == [[0, 1], [1, 2]]
    gamma = n[0] * n[1]
    assert np.allclose(res.forces, -gamma, rtol=1e-12)
    assert res.kkt["min_w"] > -1e-12


@pytest.mark.parametrize("dim,n,phi", [(2, 32, 0.8), (3, 32, 0.6)])
def test_short_run_has_no_overlap_and_satisfies_kkt(dim, n, phi):
    x, radii, box, _ = isotropic_packing(dim, n, phi, seed=5)
    sim = Simulation(x, radii, box)
    while sim.strain < 0.05:
        info = sim.step(0.05)
        assert not info.jammed
        assert info.kkt["min_f"] >= -1e-10 and info.kkt["min_w"] >= -1e-9 and info.kkt["max_fw"] <= 1e-9
        assert info.kkt["backward"] <= 1e-12  # dense exact solves: rounding only
    assert sim.events > 0 and sim.max_kkt["backward"] <= 1e-12
    assert sim.max_overlap < 1e-9
    assert max_overlap(sim.x, sim.radii, sim.box) < 1e-9
    # force balance of the drag, xi0 V = T f, with T rebuilt independently from the positions
    pairs, _, res = sim.forces()
    T = build_network(sim.x, pairs, sim.box).T()
    assert np.allclose(T @ res.forces, sim.last.velocities.ravel(), atol=1e-12)
    assert np.abs(sim.last.velocities).max() > 0


def test_same_seed_same_trajectory():
    runs = []
    for _ in range(2):
        x, radii, box, _ = isotropic_packing(2, 16, 0.78, seed=11)
        sim = Simulation(x, radii, box)
        while sim.strain < 0.05:
            sim.step(0.05)
        runs.append((sim.x.copy(), sim.events))
    assert runs[0][1] == runs[1][1]
    assert np.array_equal(runs[0][0], runs[1][0])


def test_small_system_jams_with_exact_checks():
    x, radii, box, _ = isotropic_packing(2, 32, 0.82, seed=1)
    sim = Simulation(x, radii, box)
    state, attrs, series = shear_to_jam(sim, min_strain=0.1, max_strain=2.0)
    assert attrs["outcome"] == "jammed"
    assert attrs["force_balance"] <= 1e-9
    assert attrs["min_f0_over_mean"] >= -1e-9
    assert attrs["isostatic"]
    assert np.linalg.norm(state.forces) == pytest.approx(1.0)
    assert max_overlap(state.positions, state.radii, state.box) < 1e-9
    assert 0.0 < attrs["mu_star"] < 1.0
    assert series.shape[1] == 5


def test_flow_samples_have_physical_pressure():
    x, radii, box, _ = isotropic_packing(2, 16, 0.7, seed=3)
    samples, attrs, _ = sample_flow(Simulation(x, radii, box), strain=0.2, transient=0.1, sample_every=0.05)
    assert len(samples) == 5
    for s in samples:
        assert s.attrs["p"] >= 0 and np.all(s.forces > 0)


@pytest.mark.parametrize("args,msg", [
    (["--dim", "2", "--n", "31", "--phi", "0.8"], "even"),
    (["--dim", "2", "--n", "32", "--phi", "0"], "phi"),
    (["--dim", "2", "--n", "32", "--phi", "0.95"], "above what"),
    (["--dim", "2", "--n", "32", "--phi", "nan"], "not a finite number"),
    (["--dim", "2", "--n", "32", "--phi", "0.8", "--max-strain", "nan"], "not a finite number"),
    (["--dim", "2", "--n", "32", "--phi", "0.8", "--max-strain", "inf"], "not a finite number"),
    (["--dim", "2", "--n", "32", "--phi", "0.8", "--min-strain=-inf"], "not a finite number"),
    (["--dim", "2", "--n", "abc", "--phi", "0.8"], "invalid int value"),
    (["--dim", "2", "--n", "32", "--phi", "0.8", "--gap-tol", "1e400"], "not a finite number"),
])
def test_bad_arguments_give_one_clear_line(tmp_path, capsys, args, msg):
    out = tmp_path / "x.h5"
    assert main(["shear-jam", *args, "--seed", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jamflow: error:") and msg in err and err.count("\n") == 1
    assert not out.exists()


def test_a_flow_with_too_many_snapshots_is_refused_before_it_runs(tmp_path, capsys):
    out = tmp_path / "flow.h5"
    assert main(["flow", "--dim", "2", "--n", "16", "--phi", "0.6", "--seed", "1", "--strain", "1",
                 "--transient", "0", "--sample-every", "1e-20", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "more snapshots than a run keeps" in err and not out.exists()
    assert main(["flow", "--dim", "2", "--n", "16", "--phi", "0.6", "--seed", "1", "--strain", "1",
                 "--transient", "0", "--sample-every", "1e-6", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "snapshots" in err and not out.exists()
    # 1e-21 cannot advance a strain of 1: refused, not an endless loop
    assert main(["flow", "--dim", "2", "--n", "16", "--phi", "0.6", "--seed", "1", "--strain", "1e-17",
                 "--transient", "1", "--sample-every", "1e-21", "--out", str(out)]) == 2
    assert "below 1e-9" in capsys.readouterr().err


def test_an_unjammed_run_reports_the_strain_it_gave_up_at(tmp_path, capsys):
    out = tmp_path / "x.h5"
    assert main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.6", "--seed", "1", "--min-strain", "0",
                 "--max-strain", "0.002", "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert "unjammed by strain 0.002," in line and "nan" not in line
    assert out.exists()


def test_dimension_other_than_2_or_3_is_refused():
    with pytest.raises(PackingError):
        isotropic_packing(4, 16, 0.5, 1)


# -- sparse active sets (> DENSE_LIMIT contacts): the factor cache, CG and the mirror flow --------

@pytest.fixture(scope="module")
def start256():
    return isotropic_packing(2, 256, 0.80, 1)[:3]


def _shear_to(x, radii, box, strain, between_steps=None, **config):
    sim = Simulation(x, radii, box, EngineConfig(**config))
    while sim.strain < strain:
        sim.step(strain)
        if between_steps:
            between_steps(sim)
    return sim


def _max_distance(xa, xb, box):
    n = len(xa)
    pairs = np.c_[np.arange(n), np.arange(n) + n]
    return float(np.linalg.norm(separations(np.vstack([xa, xb]), pairs, box), axis=1).max())


def test_factor_cache_runs_cg_and_matches_fresh_factorisations(start256):
    reuse = _shear_to(*start256, 0.02)
    fresh = _shear_to(*start256, 0.02, reuse_factor=False)
    assert reuse.cache.n_pcg > 100  # the CG path ran (dense sets, <= DENSE_LIMIT contacts, never use it)
    assert reuse.events == fresh.events > 20
    assert _max_distance(reuse.x, fresh.x, reuse.box) < 1e-9


def test_sampling_the_forces_does_not_change_the_trajectory(start256):
    plain = _shear_to(*start256, 0.01)
    sampled = _shear_to(*start256, 0.01, between_steps=lambda sim: sim.forces())
    assert np.array_equal(plain.x, sampled.x)


def test_mirror_flow_of_a_sparse_system(start256):
    # x -> -x with gammadot -> -gammadot, through the CG path
    x, radii, box = start256
    ref = _shear_to(x, radii, box, 0.02)
    mirror = _shear_to(wrap(x * np.array([-1.0, 1.0]), box), radii, box, 0.02, shear_rate=-1.0)
    assert mirror.events == ref.events
    assert _max_distance(wrap(mirror.x * np.array([-1.0, 1.0]), ref.box), ref.x, ref.box) < 1e-9


def test_warm_up_reaches_the_sparse_cg_path():
    # `workflow warm` relies on it to compile the CG and supernodal kernels before parallel jobs start
    assert warm_sparse_solves() >= 1


@pytest.mark.parametrize("name", ["flow_3d_n1000", "flow_2d_n1000"])
def test_engine_reproduces_the_reference_trajectory_of_the_saved_windows(name):
    # the references were run from the same saved states by the engine of 33b56a5 (SuperLU / own
    # supernodal factors, PCG with low-rank corrections): the same 250 events, and positions within
    # 1e-9 d, are the same physics whatever the linear algebra
    from pathlib import Path

    from jamflow.bench.measure import saved_state_simulation
    data = Path(__file__).parent / "data"
    ref = np.load(data / f"reference_{name}.npz")
    sim = saved_state_simulation(str(data / f"{name}.npz"))
    while sim.events < int(ref["events"]):
        sim.step()
    assert sim.steps == int(ref["steps"])
    assert abs(sim.strain - float(ref["strain"])) < 1e-12
    d = sim.x - ref["x"]
    d -= np.round(d / sim.lengths) * sim.lengths  # the same particle may sit in another image
    assert np.abs(d).max() < 1e-9
    assert sim.max_overlap < sim.config.overlap_tol and sim.max_kkt["backward"] < 1e-12


def test_a_jammed_state_has_every_contact_of_its_support_closed():
    # 2D N = 32 phi = 0.82 seed 6 jams at strain 0.134 with support gaps up to 6.9e-7 d left by the
    # relaxed projections before the jam (the hold tolerance); close_jam shears on by 8.6e-7 and
    # moves the particles until every gap is below 0.1 gap_tol, without an overlap
    x, radii, box, _ = isotropic_packing(2, 32, 0.82, seed=6)
    sim = Simulation(x, radii, box)
    state, attrs, _ = shear_to_jam(sim, 0.0, 1.0)
    assert attrs["jammed"]
    r = separations(state.positions, state.pairs, state.box)
    gaps = np.linalg.norm(r, axis=1) - radii[state.pairs].sum(axis=1)
    assert np.abs(gaps).max() <= 0.1 * sim.config.gap_tol
    assert attrs["jam_close_strain_added"] > 1e-7 and attrs["jam_close_passes"] >= 1
    assert attrs["jam_close_overlap"] <= 0.1 * sim.config.gap_tol
    assert attrs["force_balance"] < 1e-12 and attrs["isostatic"] and attrs["min_f0_over_mean"] > 0


def test_numba_cache_directory_follows_the_source_tree(tmp_path):
    # one directory per hash of the package's sources: an edit anywhere recompiles everything
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    src = Path(__file__).resolve().parents[1] / "src" / "jamflow"
    copy = tmp_path / "jamflow"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__"))
    probe = "import os, jamflow; print(os.environ['NUMBA_CACHE_DIR'])"

    def cache_dir():
        out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=tmp_path,
                             env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tmp_path)}, timeout=120)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip()

    first = cache_dir()
    assert first.startswith(str(copy / "__pycache__" / "numba-")) and cache_dir() == first
    kernels = copy / "linalg" / "factor_kernels.py"  # a subpackage's module counts too
    kernels.write_text(kernels.read_text() + "\n# an edit\n")
    assert cache_dir() != first
