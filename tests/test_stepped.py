"""The stepped engine (jamflow.engine.stepped): analytic two- and three-particle cases, first-order
convergence to the exact trajectory, no overlap, jammed states as exact as the exact engine's,
sampling that leaves the trajectory alone."""
import math

import numpy as np
import pytest

from jamflow.bench.stepped_front import rms_difference, shear_by
from jamflow.core.geometry import Box, max_overlap
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.protocols import sample_flow, shear_to_jam
from jamflow.engine.settings import EngineConfig
from jamflow.engine.simulation import Simulation
from jamflow.engine.stepped import SteppedSimulation, simulation

STEP = 1e-3


def stepped(step=STEP, **settings):
    return EngineConfig(engine="stepped", strain_step=step, **settings)


def test_the_engine_setting_picks_the_simulation():
    x, radii, box, _ = isotropic_packing(2, 16, 0.7, seed=1)
    assert type(simulation(x, radii, box, EngineConfig())) is Simulation
    assert type(simulation(x, radii, box, stepped())) is SteppedSimulation
    with pytest.raises(ValueError, match="engine"):
        EngineConfig(engine="leapfrog")


def test_two_spheres_roll_as_the_analytic_solution():
    # r = x1 - x0 = (-1.99, 0.6): contact at t = 1.19 / 0.6, then rolling with cot(theta) = cot(theta0) + t,
    # the pair separating at theta = 90 deg (4/3 later); p = -cos(theta) sin(theta) / 2 / (D V)
    box = Box(np.array([10.0, 10.0]), 0.0)
    sim = SteppedSimulation(np.array([[5.0, 5.0], [3.01, 5.6]]), np.array([0.5, 0.5]), box, stepped())
    t_contact, cot0 = 1.19 / 0.6, -0.8 / 0.6
    worst, separated_at = 0.0, None
    while sim.strain < 4.0:
        info = sim.step(4.0)
        t = sim.strain - info.dt  # the step's forces are those of its start
        if t_contact + 5 * STEP < t < t_contact + 1.2:
            theta = math.atan2(1.0, cot0 + (t - t_contact))
            worst = max(worst, abs(info.p * 2 * 100 + math.cos(theta) * math.sin(theta) / 2))
        if info.n_active == 0 and separated_at is None and t > t_contact + 0.1:
            separated_at = t
    assert worst < 5 * STEP  # first order in the step
    assert separated_at == pytest.approx(t_contact + 4.0 / 3.0, abs=5 * STEP)
    assert sim.max_overlap < 1e-12


def test_three_particle_chain_has_the_exact_forces():
    # a straight touching chain 0-1-2 at 30 deg: N = [[2, -1], [-1, 2]], equal gamma -> f = -gamma on both
    box = Box(np.array([12.0, 12.0]), 0.0)
    n = np.array([math.cos(math.radians(150)), math.sin(math.radians(150))])
    x = np.full((3, 2), 6.0) + np.outer([0, 1, 2], n)
    sim = SteppedSimulation(x, np.full(3, 0.5), box, stepped())
    sim.step()
    keys, forces = sim.step_forces
    assert keys.tolist() == [1, 5]
    assert np.allclose(forces, -n[0] * n[1], rtol=1e-10)


def _run_from(x0, radii, box0, config, strain):
    return shear_by(simulation(x0, radii, box0, config), strain)


@pytest.mark.parametrize("dim,n,phi", [(2, 32, 0.82), (3, 32, 0.6)])
def test_stepped_trajectory_converges_to_the_exact_one_at_first_order(dim, n, phi):
    x, radii, box, _ = isotropic_packing(dim, n, phi, seed=3)
    flow = _run_from(x, radii, box, EngineConfig(), 0.1)  # a flowing start
    x0, box0 = flow.x, flow.box
    fine = EngineConfig(max_displacement=3e-5, max_strain_step=3e-5)  # the exact engine's own caps below the steps'
    exact = _run_from(x0, radii, box0, fine, 0.01)
    assert exact.events > 0
    steps = [2e-3, 1e-3, 5e-4, 2.5e-4]
    errors = [rms_difference(exact.x, _run_from(x0, radii, box0, stepped(s), 0.01).x, exact.box) for s in steps]
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 0.7 < order < 2.0, errors
    assert errors[-1] < 2e-5


def test_stepped_flow_has_no_overlap_and_samples_exact_forces():
    x, radii, box, _ = isotropic_packing(3, 64, 0.6, seed=2)
    sim = simulation(x, radii, box, stepped())
    samples, attrs, _ = sample_flow(sim, strain=0.1, transient=0.05, sample_every=0.05)
    assert len(samples) == 3 and attrs["max_overlap"] < 1e-9
    assert max_overlap(sim.x, sim.radii, sim.box) < 1e-9
    for s in samples:
        assert s.attrs["p"] > 0 and (s.forces > 0).all()
        assert max_overlap(s.positions, s.radii, s.box) < 1e-9


def test_sampling_does_not_change_the_stepped_trajectory():
    x, radii, box, _ = isotropic_packing(3, 64, 0.6, seed=2)
    plain, sampled = simulation(x, radii, box, stepped()), simulation(x, radii, box, stepped())
    for _ in range(30):
        plain.step()
        sampled.step()
        sampled.sampled()
    assert np.array_equal(plain.x, sampled.x)


def test_stepped_jammed_state_passes_the_exact_checks():
    x, radii, box, _ = isotropic_packing(2, 32, 0.82, seed=1)
    sim = simulation(x, radii, box, stepped())
    state, attrs, _ = shear_to_jam(sim, min_strain=0.1, max_strain=2.0)
    assert attrs["outcome"] == "jammed" and attrs["exact_handovers"] >= 1
    assert attrs["force_balance"] <= 1e-9
    assert attrs["min_f0_over_mean"] >= -1e-9
    assert attrs["isostatic"]
    assert max_overlap(state.positions, state.radii, state.box) < 1e-9
    assert 0.0 < attrs["mu_star"] < 1.0


def test_same_seed_same_stepped_trajectory():
    runs = []
    for _ in range(2):
        x, radii, box, _ = isotropic_packing(3, 32, 0.6, seed=11)
        sim = _run_from(x, radii, box, stepped(), 0.05)
        runs.append(sim.x)
    assert np.array_equal(*runs)


def test_steps_land_on_the_strain_limit_without_a_sliver_step():
    """Steps of 1e-3 to a limit of 0.3 (not a float multiple of the step): the last step ends on the
    limit exactly, none is shorter than half a step (a sliver step of a rounding error would open
    every contact: h / dt), and every sample along the way has its contacts."""
    x, radii, box, _ = isotropic_packing(3, 64, 0.61, seed=1)
    sim = simulation(x, radii, box, stepped())
    shortest = np.inf
    while sim.strain < 0.3:
        info = sim.advance(0.3, 0.3, 1)
        shortest = min(shortest, info.dt)
    assert sim.strain == 0.3 and sim.steps == 300 and shortest > 0.5 * STEP
    samples, _, _ = sample_flow(simulation(x, radii, box, stepped()), strain=0.6, transient=0.3, sample_every=0.1)
    assert len(samples) == 7 and all(s.attrs["p"] > 0 for s in samples)
