"""The dynamics does not depend on particle order, on a rigid translation, or on how the
Lees–Edwards offset is represented, and the mirror image x -> -x sheared with gammadot -> -gammadot
is the mirror of the flow (docs/physics.md §7)."""
import numpy as np
import pytest

from jamflow.core.geometry import Box, wrap
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.protocols import shear_to_jam
from jamflow.engine.simulation import EngineConfig, Simulation


@pytest.fixture(scope="module")
def reference():
    x, radii, box, _ = isotropic_packing(2, 32, 0.82, seed=1)
    _, attrs, _ = shear_to_jam(Simulation(x, radii, box), 0.0, 1.0)
    assert attrs["outcome"] == "jammed"
    return x, radii, box, attrs


def _jam(x, radii, box):
    _, attrs, _ = shear_to_jam(Simulation(x, radii, box), 0.0, 1.0)
    return attrs


def _same(a, b):
    assert a["outcome"] == b["outcome"] == "jammed"
    assert a["jam_strain"] == pytest.approx(b["jam_strain"], rel=1e-6)
    assert a["mu_star"] == pytest.approx(b["mu_star"], rel=1e-5)
    assert a["n_contacts_nonrattler"] == b["n_contacts_nonrattler"]


def test_particle_order(reference):
    x, radii, box, ref = reference
    perm = np.random.default_rng(0).permutation(len(x))
    _same(ref, _jam(x[perm], radii[perm], box))


@pytest.mark.parametrize("shift", [(0.37, 0.0), (0.0, 0.41), (1.3, 2.9)])
def test_rigid_translation(reference, shift):
    # a shift along y adds a uniform affine velocity: relative motion, hence the physics, unchanged
    x, radii, box, ref = reference
    _same(ref, _jam(wrap(x + np.array(shift), box), radii, box))


def test_lees_edwards_offset_representation(reference):
    # strain 1 in a square box puts the image offset at L_y mod L_x = 0: the same geometry
    x, radii, box, ref = reference
    attrs = _jam(x, radii, Box(box.lengths, 1.0))
    _same(ref, attrs)


def test_mirror_image_sheared_backwards(reference):
    # x -> -x maps the flow v_x = y onto v_x = -y: the mirror configuration sheared with
    # gammadot = -1 jams at the same strain, with the same contacts and the opposite shear stress
    x, radii, box, ref = reference
    mirror = wrap(x * np.array([-1.0, 1.0]), box)
    _, attrs, _ = shear_to_jam(Simulation(mirror, radii, box, EngineConfig(shear_rate=-1.0)), 0.0, 1.0)
    assert attrs["outcome"] == "jammed"
    assert attrs["jam_strain"] == pytest.approx(ref["jam_strain"], rel=1e-6)
    assert attrs["mu_star"] == pytest.approx(-ref["mu_star"], rel=1e-5)
    assert attrs["n_contacts_nonrattler"] == ref["n_contacts_nonrattler"]


def test_mirror_image_sheared_forwards_differs(reference):
    # the same mirror configuration sheared the usual way is a different experiment: the test
    # above can fail
    x, radii, box, ref = reference
    attrs = _jam(wrap(x * np.array([-1.0, 1.0]), box), radii, box)
    assert attrs["outcome"] != "jammed" or abs(attrs["jam_strain"] - ref["jam_strain"]) > 1e-3 * ref["jam_strain"]
