"""Extreme but valid inputs: the smallest systems, very dilute and nearly jammed packings, boxes
smaller than three diameters. Each either works (with its invariants) or refuses with one line."""
import numpy as np
import pytest

from jamflow.analysis.prune import prune_state
from jamflow.cli import main
from jamflow.core.network import build_network, coordination, isostatic_count
from jamflow.core.state_file import read_state
from jamflow.engine.simulation import EngineConfig


def _shear_jam(tmp_path, dim, n, phi, max_strain, seed=1):
    out = tmp_path / f"D{dim}_N{n}_phi{phi}.h5"
    code = main(["shear-jam", "--dim", str(dim), "--n", str(n), "--phi", str(phi), "--seed", str(seed),
                 "--min-strain", "0", "--max-strain", str(max_strain), "--out", str(out)])
    return code, out


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jamflow: error:"), err
    for needle in needles:
        assert needle in err, err
    return err


def _assert_jammed_invariants(state):
    assert state.attrs["jammed"] is True
    net = build_network(state.positions, state.pairs, state.box)
    f = state.forces
    assert np.linalg.norm(net.T() @ f) / np.linalg.norm(f) < 1e-10
    assert f.min() >= 0
    coord = coordination(state.pairs, state.n, state.dim)
    assert coord.n_contacts == isostatic_count(coord.n_nonrattlers, state.dim)
    gaps = net.dist - state.radii[state.pairs].sum(axis=1)
    assert -gaps.min() < 1e-8  # no overlap
    # contacts may stay open up to hold_tol after a projection fallback (2D N=32 phi=0.84 seed 1: 4.4e-7 d)
    assert gaps.max() < EngineConfig.hold_tol
    assert gaps.max() <= state.attrs["max_closed_gap"] + 1e-15


def test_smallest_2d_system_jams_isostatic(tmp_path, capsys):
    code, out = _shear_jam(tmp_path, 2, 16, 0.82, 3)
    assert code == 0
    _, state = read_state(out)
    _assert_jammed_invariants(state)
    table = prune_state(state, [0, 1, 2])
    assert table.singular.iloc[0] and not table.singular.iloc[1:].any()
    assert np.isfinite(table.p.iloc[1:]).all() and (table.p.iloc[1:] > 0).all()


def test_dilute_run_reports_unjammed_and_cannot_be_pruned(tmp_path, capsys):
    code, out = _shear_jam(tmp_path, 2, 32, 0.1, 3)
    assert code == 0 and "unjammed" in capsys.readouterr().out
    _, state = read_state(out)
    assert state.attrs["jammed"] is False and state.attrs["outcome"] == "unjammed"
    assert state.box.strain == pytest.approx(3.0)
    assert state.attrs["max_overlap"] < 1e-9
    assert coordination(state.pairs, state.n, 2).n_nonrattlers == 0
    assert main(["inspect", str(out)]) == 0
    capsys.readouterr()
    # pruning an unjammed state used to end in an IndexError traceback from pandas
    assert main(["prune", str(out), "--out", str(tmp_path / "p.csv")]) == 2
    _one_line_error(capsys, "not a shear-jammed state")
    assert not (tmp_path / "p.csv").exists()


def test_just_below_the_protocol_jamming_density(tmp_path, capsys):
    # 2D N=32: the soft-sphere start reaches phi = 0.84; there the run jams almost at once
    code, out = _shear_jam(tmp_path, 2, 32, 0.84, 1)
    assert code == 0
    _, state = read_state(out)
    _assert_jammed_invariants(state)
    assert state.attrs["jam_strain"] < 0.5
    capsys.readouterr()
    code, out = _shear_jam(tmp_path, 2, 32, 0.845, 1)
    assert code == 2 and not out.exists()
    _one_line_error(capsys, "phi = 0.845", "lower phi")


@pytest.mark.parametrize("dim, n, phi", [(2, 2, 0.5), (2, 4, 0.6), (3, 4, 0.3), (2, 8, 0.8), (3, 16, 0.62)])
def test_box_below_three_diameters_is_refused(tmp_path, capsys, dim, n, phi):
    code, out = _shear_jam(tmp_path, dim, n, phi, 1)
    assert code == 2 and not out.exists() and list(tmp_path.iterdir()) == []
    _one_line_error(capsys, "box side", "two images")


@pytest.mark.parametrize("argv, needle", [
    (["--n", "15"], "even"), (["--n", "0"], "even"), (["--phi", "1.2"], "phi"), (["--phi", "-0.1"], "phi"),
    (["--max-strain", "-1"], "max_strain"), (["--max-displacement", "0"], "max_displacement"),
    (["--gap-tol", "nan"], "--gap-tol: 'nan' is not a finite number"),
    (["--seed", str(2**70)], "outside 0..2**63-1"), (["--seed", "-1"], "outside 0..2**63-1"),
])
def test_impossible_run_arguments_are_one_line(tmp_path, capsys, argv, needle):
    base = {"--dim": "2", "--n": "16", "--phi": "0.8", "--seed": "1", "--max-strain": "1"}
    for key, value in zip(argv[::2], argv[1::2]):
        base[key] = value
    args = ["shear-jam", "--out", str(tmp_path / "x.h5")] + [v for kv in base.items() for v in kv]
    assert main(args) == 2
    _one_line_error(capsys, needle)
    assert list(tmp_path.iterdir()) == []
