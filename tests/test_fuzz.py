"""Fuzzed inputs: every reader path (`jamflow inspect`, `prune`, `flow-analysis`) answers a broken
file with one line `jamflow: error: ...` and exit status 2, never a traceback, and writes
nothing; a broken scene config is one ConfigError line. (Basic truncation / foreign-file /
NaN / out-of-range cases of io.read_state itself are in test_io.py.)"""
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest
import yaml

from jamflow.cli import main
from jamflow.core.errors import ConfigError
from jamflow.pipeline.scenes import load_scene


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    jam, flow = d / "jam.h5", d / "flow.h5"
    assert main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.82", "--seed", "1", "--min-strain", "0",
                 "--max-strain", "3", "--out", str(jam)]) == 0
    assert main(["flow", "--dim", "2", "--n", "16", "--phi", "0.7", "--seed", "1", "--strain", "0.1",
                 "--transient", "0.05", "--sample-every", "0.05", "--out", str(flow)]) == 0
    return {"jam": jam, "flow": flow}


def _commands(path, out):
    return [["inspect", str(path)], ["inspect", str(path), "--group", "samples/0"],
            ["prune", str(path), "--out", str(out)], ["flow-analysis", str(path), "--out", str(out)]]


def _refused(capsys, argv, out):
    """main(argv) exits 2 with one error line and no output file; returns the line."""
    capsys.readouterr()
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, (argv, err)
    assert err.count("\n") == 1 and err.startswith("jamflow: error:"), (argv, err)
    assert not out.exists() and not list(out.parent.glob(f".{out.name}.*"))
    return err


def _mutated(files, tmp_path, kind, mutate):
    path = tmp_path / f"{kind}.h5"
    shutil.copy(files[kind], path)
    with h5py.File(path, "r+") as h5:
        mutate(h5)
    return path


def _replace(h5, name, data):
    del h5[name]
    h5[name] = data


def _overlap(h5):
    x = h5["state/positions"][()]
    x[1] = x[0] + 0.3  # inside particle 0
    h5["state/positions"][...] = x


def _coincide(h5):
    x = h5["state/positions"][()]
    pairs = h5["state/contacts/pairs"][()]
    x[pairs[0, 1]] = x[pairs[0, 0]]
    h5["state/positions"][...] = x


MUTATIONS = {
    "positions_wrong_dim": lambda h5: _replace(h5, "state/positions", np.zeros((16, 3))),
    "positions_1d": lambda h5: _replace(h5, "state/positions", np.zeros(32)),
    "positions_strings": lambda h5: _replace(h5, "state/positions", np.full((16, 2), b"ab")),
    "positions_group": lambda h5: (h5.__delitem__("state/positions"), h5.create_group("state/positions")),
    "positions_inf": lambda h5: h5["state/positions"].__setitem__((3, 1), np.inf),
    "radii_negative": lambda h5: h5["state/radii"].__setitem__(0, -0.5),
    "box_3d_in_2d": lambda h5: _replace(h5, "state/box", np.ones(3) * 5),
    "box_zero": lambda h5: h5["state/box"].__setitem__(0, 0.0),
    "pairs_three_columns": lambda h5: _replace(h5, "state/contacts/pairs", np.zeros((5, 3), dtype=np.int64)),
    "pairs_float": lambda h5: _replace(h5, "state/contacts/pairs", np.array([[0.0, 1.5]])),
    "pairs_missing_particle": lambda h5: h5["state/contacts/pairs"].__setitem__((0, 1), 16),
    "pairs_negative": lambda h5: h5["state/contacts/pairs"].__setitem__((0, 0), -1),
    "pairs_reversed": lambda h5: h5["state/contacts/pairs"].__setitem__(0, h5["state/contacts/pairs"][0][::-1]),
    "forces_short": lambda h5: _replace(h5, "state/contacts/forces", np.ones(2)),
    "forces_nan": lambda h5: h5["state/contacts/forces"].__setitem__(0, np.nan),
    "no_contacts_group": lambda h5: h5.__delitem__("state/contacts"),
    "strain_nan": lambda h5: h5["state"].attrs.__setitem__("strain", np.nan),
    "strain_text": lambda h5: h5["state"].attrs.__setitem__("strain", "abc"),
    "n_mismatch": lambda h5: h5.attrs.__setitem__("n", 17),
    "n_text": lambda h5: h5.attrs.__setitem__("n", "sixteen"),
    "dim_four": lambda h5: h5.attrs.__setitem__("dim", 4),
    "dim_float": lambda h5: h5.attrs.__setitem__("dim", 2.5),
    "format_other": lambda h5: h5.attrs.__setitem__("format", "jamflow-state/2"),
    "no_phi": lambda h5: h5.attrs.__delitem__("phi"),
    "overlap": _overlap,
    "coincident": _coincide,
    "state_is_dataset": lambda h5: (h5.__delitem__("state"), h5.create_dataset("state", data=1.0)),
}


@pytest.mark.parametrize("name", sorted(MUTATIONS))
def test_corrupted_jammed_file_is_refused_by_every_reader(files, tmp_path, capsys, name):
    path = _mutated(files, tmp_path, "jam", MUTATIONS[name])
    out = tmp_path / "out.csv"
    for argv in _commands(path, out):
        _refused(capsys, argv, out)


FLOW_MUTATIONS = {
    "sample_positions_nan": lambda h5: h5["samples/1/positions"].__setitem__((0, 0), np.nan),
    "sample_key_not_int": lambda h5: h5.move("samples/1", "samples/one"),
    "samples_is_dataset": lambda h5: (h5.__delitem__("samples"), h5.create_dataset("samples", data=[1, 2])),
    "sample_pairs_missing_particle": lambda h5: h5["samples/0/contacts/pairs"].__setitem__((0, 1), 99),
    "sample_overlap": lambda h5: h5["samples/0/positions"].__setitem__(
        1, h5["samples/0/positions"][0] + 0.2),
}


@pytest.mark.parametrize("name", sorted(FLOW_MUTATIONS))
def test_corrupted_flow_file_is_refused_by_flow_analysis(files, tmp_path, capsys, name):
    path = _mutated(files, tmp_path, "flow", FLOW_MUTATIONS[name])
    out = tmp_path / "out.csv"
    _refused(capsys, ["flow-analysis", str(path), "--out", str(out)], out)


@pytest.mark.parametrize("kind", ["jam", "flow"])
def test_truncated_at_many_lengths(files, tmp_path, capsys, kind):
    raw = files[kind].read_bytes()
    out = tmp_path / "out.csv"
    for frac in (0.0, 0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99):
        path = tmp_path / f"t{frac}.h5"
        path.write_bytes(raw[: int(len(raw) * frac)])
        for argv in _commands(path, out):
            _refused(capsys, argv, out)


@pytest.mark.parametrize("kind", ["jam", "flow"])
def test_random_byte_corruption_never_raises(files, tmp_path, capsys, kind):
    """Flip random bytes (fixed seed): each reader either succeeds (the bytes were unused or still
    valid data) or refuses with one line and writes nothing; no exception escapes."""
    raw = bytearray(files[kind].read_bytes())
    rng = np.random.default_rng(7)
    out = tmp_path / "out.csv"
    outcomes = {0: 0, 2: 0}
    for trial in range(25):
        data = bytearray(raw)
        for pos in rng.integers(0, len(data), size=rng.integers(1, 40)):
            data[pos] = rng.integers(0, 256)
        path = tmp_path / f"c{trial}.h5"
        path.write_bytes(bytes(data))
        for argv in _commands(path, out)[::2] + [["flow-analysis", str(path), "--out", str(out)]]:
            capsys.readouterr()
            code = main(argv)
            err = capsys.readouterr().err
            assert code in (0, 2), (argv, code)
            if code == 2:
                assert err.count("\n") == 1 and err.startswith("jamflow: error:"), err
                assert not out.exists()
            outcomes[code] += 1
            out.unlink(missing_ok=True)
    assert outcomes[2] > 0


def test_subprocess_shows_no_traceback(files, tmp_path):
    path = _mutated(files, tmp_path, "jam", MUTATIONS["coincident"])
    out = tmp_path / "out.csv"
    proc = subprocess.run([sys.executable, "-m", "jamflow", "prune", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert not out.exists()


def test_directory_and_missing_file(tmp_path, capsys):
    out = tmp_path / "out.csv"
    for target in (tmp_path, tmp_path / "missing.h5"):
        for argv in _commands(target, out):
            _refused(capsys, argv, out)


# -- scene config -------------------------------------------------------------------------------

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("override, needle", [
    ({"bogus": 1}, "bogus"),
    ({"shear_jam": {"max_strain": "ten"}}, "max_strain"),
    ({"shear_jam": {"max_strain": -1}}, "max_strain"),
    ({"shear_jam": {"min_strain": 5, "max_strain": 1}}, "min_strain"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.95, "seeds": [1]}]}}, "impossible"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": -0.1, "seeds": [1]}]}}, "phi"),
    ({"shear_jam": {"ensembles": [{"dim": 4, "n": 32, "phi": 0.5, "seeds": [1]}]}}, "dim"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": -32, "phi": 0.8, "seeds": [1]}]}}, "ensembles/0/n"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 31, "phi": 0.8, "seeds": [1]}]}}, "multiple of 2"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.8, "seeds": {"first": 1, "count": -3}}]}},
     "count"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.8}]}}, "seeds"),
    ({"shear_jam": {"ensembles": "all"}}, "ensembles"),
    ({"flow": {"sample_every": 0}}, "sample_every"),
    ({"shear_jam": 5}, "shear_jam"),
    ({"prune": {"m_dense": -1}}, "m_dense"),
    ({"prune": {"n_log": 2.5}}, "n_log"),
    ({"flow": {"ensembles": [{"dim": 3, "n": 32, "phi": [0.5, 0.9], "seeds": [1]}]}}, "impossible"),
    ({"engine": {"max_displacement": -1}}, "max_displacement"),
    ({"engine": {"warp": 9}}, "warp"),
    ({"spectra": {"omega_grid": {"lo": 2.0, "hi": 1.0}}}, "omega_grid"),
    ({"fits": {"theta_window": [0.5, 0.1]}}, "theta_window"),
    # a schema's bounds let NaN through (every comparison with it is false): refused before validation
    ({"flow": {"ensembles": [{"dim": 2, "n": 32, "phi": float("nan"), "seeds": [1]}]}}, "not a finite number"),
    ({"shear_jam": {"max_strain": float("inf")}}, "shear_jam.max_strain = inf"),
    ({"engine": {"gap_tol": float("nan")}}, "engine.gap_tol = nan"),
    ({"flow": {"sample_every": float("-inf")}}, "not a finite number"),
    # resource bounds: refused before the DAG is built
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.8, "seeds": {"first": 1, "count": 1000000}}]}},
     "more than 100000 runs"),
])
def test_scene_fuzz_gives_one_line(override, needle):
    with pytest.raises(ConfigError) as exc:
        load_scene({"scene": "smoke", **override}, ROOT)
    msg = str(exc.value)
    assert "\n" not in msg and needle in msg, msg
    assert "smoke.yaml" in msg


def test_scene_file_not_a_mapping_or_not_yaml(tmp_path):
    for name in ("config", "workflow"):
        shutil.copytree(ROOT / name, tmp_path / name)
    scenes = tmp_path / "config" / "scenes"
    (scenes / "listy.yaml").write_text(yaml.safe_dump([1, 2, 3]))
    (scenes / "broken.yaml").write_text("shear_jam: {ensembles: [\n")
    for scene, needle in (("listy", "mapping"), ("broken", "YAML"), ("nope", "unknown scene")):
        with pytest.raises(ConfigError, match=needle) as exc:
            load_scene({"scene": scene}, tmp_path)
        assert "\n" not in str(exc.value)
