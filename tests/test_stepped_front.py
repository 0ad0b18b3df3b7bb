"""The stepped engine's front (jamflow.bench.stepped_front): its comparisons on data of known
answer, and every part on a tiny system."""
import numpy as np
import pytest

from jamflow.bench.stepped_front import compare_jamming, convergence_order, front_table


def _jamming(rng, shift):
    jam = np.where(rng.random(300) < 0.4, rng.exponential(1.0, 300) + shift, np.nan)
    return {"jam_strain": jam, "mu_star": rng.normal(0.17 + shift, 0.05, 120), "f0": rng.exponential(1.0, 4000)}


def test_compare_jamming_tells_equal_from_shifted_distributions():
    rng = np.random.default_rng(1)
    same = compare_jamming(_jamming(rng, 0.0), _jamming(rng, 0.0))
    shifted = compare_jamming(_jamming(rng, 0.0), _jamming(rng, 0.5))
    assert same["ks_jam_strain"] > 0.01 and same["ks_mu_star"] > 0.01
    assert shifted["ks_jam_strain"] < 1e-3 and shifted["ks_mu_star"] < 1e-3
    assert 0.3 < same["jammed_exact"] < 0.5


def test_convergence_order_of_a_known_power():
    rows = [{"step": s, "strain": 0.01, "rms": 3.0 * s ** 1.5} for s in (1e-3, 5e-4, 2.5e-4)]
    rows.append({"step": 0.0, "strain": 0.01, "rms": 1.0})  # the exact engine's row is left out
    assert convergence_order(rows, 0.01) == pytest.approx(1.5)


@pytest.mark.parametrize("part", ["cost", "trajectory", "flow", "jamming"])
def test_every_part_runs_on_a_tiny_system(part):
    strain = 0.5 if part == "jamming" else 0.02
    table = front_table(part, 2, [16], 0.8, [2e-3], [1, 2], strain, 0.01)
    assert set(table.step) == {0.0, 2e-3}
    if part == "cost":
        assert table.cost_ratio.iloc[0] == pytest.approx(1.0) and (table.cpu_per_strain > 0).all()
    if part == "flow":
        assert table.inside.iloc[0] and (table.max_overlap < 1e-9).all()


def test_the_front_figure_draws_cost_and_error(tmp_path):
    from jamflow.bench.report import front_figure

    cost = front_table("cost", 2, [16, 32], 0.8, [2e-3], [1], 0.01, 0.0)
    trajectory = front_table("trajectory", 2, [16], 0.8, [2e-3, 1e-3], [1], 0.01, 0.01)
    front_figure(cost, trajectory, {"git_commit": "test"}, tmp_path / "front")
    assert (tmp_path / "front.png").stat().st_size > 0 and (tmp_path / "front.pdf").exists()


def test_shearing_a_system_that_jams_fails_instead_of_spinning():
    from jamflow.bench.stepped_front import engine, shear_by
    from jamflow.core.errors import EngineError
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.stepped import simulation

    x, radii, box, _ = isotropic_packing(2, 32, 0.82, seed=1)  # jams within strain 2 (tests/test_engine.py)
    with pytest.raises(EngineError, match="shear-jammed"):
        shear_by(simulation(x, radii, box, engine(None)), 2.0)
