"""Complementarity residuals of the force solves (issue 33, item 5): those at the
double-precision floor of their active set (cond(N_AA) >= max_fw / eps, the last solves
before a shear jam) are recorded apart from the regular ones, with their condition number."""
import numpy as np
import pytest

import jamflow  # noqa: F401  (BLAS pinned before numpy's first use)
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.protocols import shear_to_jam
from jamflow.engine.simulation import KKT_FLOOR_CHECK, Simulation, at_precision_floor

EPS = np.finfo(np.float64).eps


def test_the_floor_criterion():
    assert at_precision_floor(0.66, 3.4e16)  # numerically singular: no correct digit
    assert at_precision_floor(1.8e-3, 8.7e13) and at_precision_floor(3.8e-5, 2.1e12)
    assert not at_precision_floor(1e-3, 1e8)  # a residual the conditioning does not explain
    assert not at_precision_floor(float("nan"), 1e8)


@pytest.fixture(scope="module")
def jammed_run():
    """3D N = 64 phi 0.62 seed 260 jams at strain ~0.58; its solves just before the jam had
    max_fw 5.4e-5 at cond(N_AA) 5e12 (measured with every step in Python)."""
    x, radii, box, _ = isotropic_packing(3, 64, 0.62, 260)
    sim = Simulation(x, radii, box)
    _, attrs, _ = shear_to_jam(sim, 0.0, 1.0)
    return sim, attrs


def test_pre_jam_solves_are_recorded_apart_with_their_condition(jammed_run):
    _, attrs = jammed_run
    assert attrs["jammed"]
    assert attrs["kkt_floor_max_fw"] > KKT_FLOOR_CHECK, attrs
    assert attrs["kkt_max_fw"] == attrs["kkt_floor_max_fw"] > attrs["kkt_max_fw_regular"]
    assert attrs["kkt_max_fw_regular"] <= KKT_FLOOR_CHECK
    assert attrs["kkt_floor_max_fw"] <= EPS * attrs["kkt_floor_cond"]
    assert 0 < attrs["jam_strain"] - attrs["kkt_floor_strain"] < 1e-4  # the last solves before the jam


def test_a_run_without_ill_conditioned_solves_has_no_floor_entry():
    x, radii, box, _ = isotropic_packing(2, 32, 0.8, 1)
    _, attrs, _ = shear_to_jam(Simulation(x, radii, box), 0.0, 0.05)
    assert attrs["kkt_floor_max_fw"] == attrs["kkt_floor_cond"] == attrs["kkt_floor_strain"] == 0.0
    assert attrs["kkt_max_fw"] == attrs["kkt_max_fw_regular"] <= KKT_FLOOR_CHECK


def test_summary_numerics_report_the_regular_worst_and_the_floor_run_apart():
    import pandas as pd

    from jamflow.pipeline.aggregate import worst_numerics
    records = pd.DataFrame([
        {"ens": "D3_N64_phi0.62", "seed": 298, "jam_strain": 1.36, "max_overlap": 1e-9, "kkt_backward": 1e-12,
         "kkt_max_fw": 0.66, "kkt_max_fw_regular": 1.8e-9, "kkt_floor_max_fw": 0.66, "kkt_floor_cond": 3.4e16,
         "kkt_floor_strain": 1.36 - 2e-10},
        {"ens": "D3_N64_phi0.62", "seed": 250, "jam_strain": 2.04, "max_overlap": 2e-9, "kkt_backward": 2e-12,
         "kkt_max_fw": 1.9e-7, "kkt_max_fw_regular": 1.9e-7, "kkt_floor_max_fw": 0.0, "kkt_floor_cond": 0.0,
         "kkt_floor_strain": 0.0},
        {"ens": "D3_N64_phi0.62", "seed": 7, "outcome": "failed"},  # a failed run has no numerics
    ])
    worst = worst_numerics(records)
    assert worst["kkt_max_fw"] == 0.66 and worst["kkt_max_fw_regular"] == 1.9e-7
    assert worst["kkt_floor"] == {"max_fw": 0.66, "cond": 3.4e16, "strain": 1.36 - 2e-10, "jam_strain": 1.36,
                                  "ens": "D3_N64_phi0.62", "seed": 298}
    assert worst_numerics(records.iloc[1:])["kkt_floor"] is None
