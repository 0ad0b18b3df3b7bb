import h5py
import numpy as np
import pytest

from jamflow.cli import main
from jamflow.core.network import build_network
from jamflow.core.state_file import State, write_states
from jamflow.core.table_files import read_csv_meta
from synthetic import soft_packing


@pytest.fixture(scope="module")
def jammed_file(tmp_path_factory):
    st = soft_packing(64, 2, 0.86, seed=1)
    st.attrs.update(jammed=True, jam_strain=2.5, long_enough=True)
    return write_states(tmp_path_factory.mktemp("j") / "jam.h5", {"phi": 0.86, "seed": 1}, state=st), st


def test_prune_cli_writes_table_with_provenance(jammed_file, tmp_path):
    path, st = jammed_file
    out, spec = tmp_path / "P.csv", tmp_path / "S.h5"
    assert main(["prune", str(path), "--out", str(out), "--spectra-out", str(spec), "--spectra-m", "0,25"]) == 0
    table, meta = read_csv_meta(out)
    assert meta["jamflow_version"] and str(path) in meta["inputs"] and "xi0 = 1" in meta["units"]
    assert '"jam_strain": 2.5' in meta["state_attrs"]
    assert table.m.iloc[0] == 0 and bool(table.singular.iloc[0]) and np.isnan(table.p.iloc[0])
    assert (table.omega_min2 <= table.rayleigh_bound * (1 + 1e-10) + 1e-15).all()
    with h5py.File(spec) as h5:
        assert sorted(h5["spectra"].keys()) == ["0", "25"]
        assert h5["spectra/25"].shape == (table.set_index("m").loc[25, "Nc"],)
    assert not list(tmp_path.glob(".*tmp"))
    assert main(["prune", str(tmp_path / "missing.h5"), "--out", str(out)]) == 2


def test_flow_analysis_pressure_from_N_matches_forces(jammed_file, tmp_path):
    # a "flow snapshot" with the LCP forces of a pruned network (f >= 0, N_AA f_A = -gamma_A on the
    # contacts that bear force): p_N from N on the bearing contacts must equal p from the forces
    from jamflow.core.geometry import particle_volume
    from jamflow.engine.contact_forces import solve_contact_forces

    _, st = jammed_file
    keep = np.argsort(st.forces)[40:]
    pairs = st.pairs[np.sort(keep)]
    net = build_network(st.positions, pairs, st.box)
    N = (net.T().T @ net.T()).toarray()
    f = solve_contact_forces(N, net.gamma).forces
    bearing = f > 0
    assert 0 < bearing.sum() < bearing.size  # some contacts open: the identity holds on the others
    sample = State(st.positions, st.radii, st.box, pairs[bearing], f[bearing], {"p": 1.0})
    phi = particle_volume(st.radii, st.dim) / st.box.volume
    path = write_states(tmp_path / "flow.h5", {"phi": phi, "seed": 1}, samples=[sample, sample])
    out = tmp_path / "X.csv"
    assert main(["flow-analysis", str(path), "--out", str(out), "--spectra-every", "1",
                 "--spectra-out", str(tmp_path / "XS.h5")]) == 0
    table, _ = read_csv_meta(out)
    assert len(table) == 2 and table.phi.iloc[0] == phi
    assert table.p_N.iloc[0] == pytest.approx(table.p.iloc[0], rel=1e-9)
    # flow coordination (FLOW_RULE): rattlers are the particles without a force-bearing contact
    touching = np.unique(pairs[bearing]).size
    assert table.N_prime.iloc[0] == table.N_prime_one.iloc[0] == touching
    assert table.z.iloc[0] == pytest.approx(2 * bearing.sum() / touching)
    assert table.N_prime_d_plus_1.iloc[0] < touching  # the static rule removes more


@pytest.mark.parametrize("argv, needle", [
    (["--m=-1"], "m = -1 is outside"), (["--m", "0,999"], "m = 999 is outside"),
    (["--spectra-m", "5000"], "spectra_m = 5000 is outside"), (["--m", "1,x"], "comma-separated integers"),
    (["--singular-tol", "nan"], "not a finite number"),
    (["--singular-tol", "0"], "singular_tol = 0: expected number in (0, 1)"),
    (["--delta-z-max", "-1"], "delta_z_max = -1: expected number in (0, 6]"),
])
def test_prune_arguments_out_of_range_are_one_line(jammed_file, tmp_path, capsys, argv, needle):
    """They used to end deep inside pandas (IndexError) or prune (AttributeError)."""
    path, _ = jammed_file
    out = tmp_path / "x.csv"
    assert main(["prune", str(path), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jamflow: error:") and needle in err[0], err
    assert not out.exists()


def test_a_closed_pipe_ends_quietly(jammed_file):
    """`jamflow inspect F | head` must not end in a BrokenPipeError traceback."""
    import subprocess
    import sys

    path, _ = jammed_file
    proc = subprocess.Popen([sys.executable, "-m", "jamflow", "inspect", str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader is gone before the first line is written
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err, err
    assert proc.returncode == 141


def test_workflow_steps_refuse_bad_inputs_and_outputs_in_one_line(jammed_file, tmp_path, capsys):
    """Found by an outside probe: each used to end in a traceback, overwrite an input, or leave
    an output behind."""
    import os

    path, _ = jammed_file
    (tmp_path / "list.json").write_text("[1]")
    (tmp_path / "empty.json").write_text("{}")
    (tmp_path / "deep.json").write_text("[" * 20000 + "]" * 20000)
    os.mkfifo(tmp_path / "fifo")
    out = tmp_path / "p.csv"
    cases = [
        ["workflow", "if-ok", "--outcome", str(tmp_path / "list.json"), "prune", str(path), "--out", str(out)],
        ["workflow", "if-ok", "--outcome", str(tmp_path / "fifo"), "prune", str(path), "--out", str(out)],
        ["workflow", "if-ok", "--outcome", str(tmp_path / "deep.json"), "prune", str(path), "--out", str(out)],
        ["workflow", "if-ok", "--outcome", str(out), "prune", str(path), "--out", str(out)],
        ["workflow", "outcomes", "--config", str(tmp_path / "empty.json"), "--out", str(out)],
        ["prune", str(path), "--out", str(out), "--spectra-delta-z", "1e308"],
        ["workflow", "write-json", "--out", str(tmp_path / "w.json"), "--json", "[" * 20000 + "]" * 20000],
        ["workflow", "run", "--outcome", str(tmp_path / "o.h5"), "shear-jam", "--dim", "2", "--n", "16", "--phi",
         "0.82", "--seed", "1", "--max-strain", "0.1", "--out", str(tmp_path / "o.h5")],
        ["shear-jam", "--dim", "2", "--n", "16", "--phi", "1e-10", "--seed", "1", "--out", str(tmp_path / "x.h5")],
        ["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.8", "--seed", "1", "--max-strain-step", "1e-320",
         "--out", str(tmp_path / "x.h5")],
        ["flow-analysis", str(path), "--out", str(out), "--spectra-every", "-1"],
        ["precision", "--system", "2,16,0.82", "--seeds", str(2**63), "--out", str(out), "--md", str(out)],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("jamflow: error:"), (argv, err)
    assert not out.exists() and not (tmp_path / "o.h5").exists() and not (tmp_path / "x.h5").exists()


def test_a_run_says_once_that_numba_compiles_and_only_then(capsys, monkeypatch):
    """A first use compiles for about a minute: the warm-up, and a run on a terminal, print one
    stderr line when numba starts compiling (not for a kernel loaded from the cache, nor after the
    command); a run whose stderr is a file or a pipe, and other commands, never do."""
    import sys

    import numba

    from jamflow.cli import COMPILING, build_parser, compile_notice

    def fresh():  # a function numba has not compiled in this process, and does not cache
        return numba.njit(lambda x: x + 1)

    def notices(args, terminal):
        monkeypatch.setattr(sys.stderr, "isatty", lambda: terminal)
        with compile_notice(args):
            assert capsys.readouterr().err == ""
            fresh()(1), fresh()(2.0)
        fresh()(3)
        return capsys.readouterr().err

    parse = build_parser().parse_args
    run = parse(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.7", "--seed", "1", "--out", "x.h5"])
    warm = parse(["workflow", "warm"])
    assert notices(run, True) == notices(warm, True) == notices(warm, False) == COMPILING + "\n"
    assert notices(run, False) == notices(parse(["inspect", "x.h5"]), True) == ""


def test_a_flow_that_jams_before_its_first_snapshot_is_counted_as_jammed(tmp_path):
    """2D N = 16 at phi 0.84 shear-jams within strain 0.5 (seed 1): a transient of 2 leaves no snapshot.
    The run is a failed one (no state to analyse), its outcome says it jammed and where, and the
    summary's flow_jams counts it."""
    import json

    import pandas as pd

    from jamflow.pipeline.aggregate import flow_jams

    outcome = tmp_path / "o.json"
    argv = ["workflow", "run", "--outcome", str(outcome), "flow", "--dim", "2", "--n", "16", "--phi", "0.84",
            "--seed", "1", "--transient", "2", "--strain", "0.1", "--sample-every", "0.05",
            "--out", str(tmp_path / "f.h5")]
    assert main(argv) == 0
    record = json.loads(outcome.read_text())
    assert record["outcome"] == "failed" and record["jammed"] is True and 0 < record["jam_strain"] < 2
    assert record["n_samples"] == 0 and "no sample" in record["error"]
    jams = flow_jams(pd.DataFrame([record | {"ens": "x", "seed": 1}]))
    assert jams["count"] == 1 and jams["jammed"][0]["jam_strain"] == record["jam_strain"]
