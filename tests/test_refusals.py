"""Requests refused in one line before any work (issue 33, sections 2 and 3): outputs that name
a directory, batch commands on a missing batch or repeated seeds, scenes that would make the
same run twice or cannot be read."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import jamflow.engine.packing
from jamflow.cli import main
from jamflow.core.errors import ConfigError
from jamflow.core.state_file import write_states
from jamflow.pipeline import scenes
from synthetic import soft_packing
from test_workflow import SNAKEMAKE, _copy_repo

ROOT = Path(__file__).resolve().parents[1]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jamflow: error:"), err
    return err[0]


@pytest.fixture
def no_run(monkeypatch):
    """A run that starts fails the test: every refusal here comes before the work."""
    def refuse(*args, **kwargs):
        raise AssertionError("the run started before its request was checked")

    monkeypatch.setattr(jamflow.engine.packing, "isotropic_packing", refuse)


RUN = ["--dim", "2", "--n", "16", "--phi", "0.8", "--seed", "1"]


@pytest.mark.parametrize("tail", ["/", "/.", "/.."])
def test_an_output_that_names_a_directory_is_refused(tmp_path, capsys, no_run, tail):
    """`--out o.h5/` used to write o.h5 (shear-jam and flow then exited 2 with it left behind,
    prune and flow-analysis exited 0)."""
    state = write_states(tmp_path / "in.h5", {"phi": 0.86, "seed": 1}, state=soft_packing(16, 2, 0.86, seed=1))
    for name, argv in [("o.h5", ["shear-jam", *RUN, "--min-strain", "0", "--max-strain", "1"]),
                       ("o.h5", ["flow", *RUN, "--strain", "0.1", "--sample-every", "0.05"]),
                       ("o.csv", ["prune", str(state)]),
                       ("o.csv", ["flow-analysis", str(state)])]:
        out = str(tmp_path / name) + tail
        assert main([*argv, "--out", out]) == 2, argv
        assert "names a directory" in _one_error_line(capsys), argv
        assert sorted(p.name for p in tmp_path.iterdir()) == ["in.h5"], argv


@pytest.mark.parametrize("argv, needle", [
    (["workflow", "jam-batch", *RUN[:6], "--seeds", "1,2,1", "--dir", "{tmp}/b", "--max-strain", "1"],
     "seed 1 is given twice"),
    (["scan", *RUN[:6], "--seeds", ",", "--max-strain", "1", "--out", "{tmp}/s.csv"], "no seed"),
    (["scan", *RUN[:6], "--seeds", "3,3", "--max-strain", "1", "--out", "{tmp}/s.csv"], "seed 3 is given twice"),
    (["workflow", "prune-batch", "--batch", "{tmp}/nope", "--dir", "{tmp}/pd"], "batch folder"),
])
def test_batch_commands_refuse_missing_batches_and_repeated_seeds(tmp_path, capsys, no_run, argv, needle):
    """jam-batch --seeds 1,1 used to exit 0 ('1 runs made, 1 kept from an interrupted batch'),
    scan --seeds , to end in a KeyError traceback, prune-batch of a missing batch to exit 0
    ('0 jammed runs pruned') having made its --dir."""
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    assert needle in _one_error_line(capsys)
    assert list(tmp_path.iterdir()) == []


SAME_RUN_TWICE = [
    ({"flow": {"ensembles": [{"dim": 2, "n": 32, "phi": [0.76, 0.78, 0.76], "seeds": [1]}]}},
     "flow/ensembles/0/phi/2: D2_N32_phi0.76 seed 1 is run by flow/ensembles/0/phi/0 too"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.8, "seeds": [1, 2]},
                                  {"dim": 2, "n": 32, "phi": 0.8, "seeds": [2, 3]}]}},
     "shear_jam/ensembles/1: D2_N32_phi0.8 seed 2 is run by shear_jam/ensembles/0 too"),
    ({"shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.8, "seeds": {"first": 1, "count": 5}},
                                  {"dim": 3, "n": 32, "phi": 0.6, "seeds": [1]},
                                  {"dim": 2, "n": 32, "phi": 0.8, "seeds": [9, 5]}]}},
     "shear_jam/ensembles/2: D2_N32_phi0.8 seed 5 is run by shear_jam/ensembles/0 too"),
    ({"flow": {"ensembles": [{"dim": 2, "n": 32, "phi": [0.7], "seeds": [4]},
                             {"dim": 2, "n": 32, "phi": [0.75, 0.7], "seeds": {"first": 3, "count": 2}}]}},
     "flow/ensembles/1/phi/1: D2_N32_phi0.7 seed 4 is run by flow/ensembles/0/phi/0 too"),
]


@pytest.mark.parametrize("override, needle", SAME_RUN_TWICE)
def test_a_scene_that_makes_a_run_twice_is_refused(override, needle):
    """Identical or overlapping ensembles used to be accepted, their files fed twice into the
    aggregates (`snakemake -n -p` showed the same CSV twice in one command)."""
    with pytest.raises(ConfigError) as exc:
        scenes.load_scene({"scene": "smoke", **override}, ROOT)
    assert "\n" not in str(exc.value) and needle in str(exc.value) and "the same run twice" in str(exc.value)


def test_ensembles_that_are_not_the_same_run_are_kept():
    """Equal (dim, n, phi) with other seeds, phi 0.82 beside 0.8200001, and a shear-jam and a
    flow run of one system and seed are different runs; the provenance lists every seed."""
    cfg = scenes.load_scene({"scene": "smoke",
                          "shear_jam": {"ensembles": [{"dim": 2, "n": 32, "phi": 0.82, "seeds": [1, 2]},
                                                      {"dim": 2, "n": 32, "phi": 0.8200001, "seeds": [1]},
                                                      {"dim": 2, "n": 32, "phi": 0.82, "seeds": [3]}]},
                          "flow": {"ensembles": [{"dim": 2, "n": 32, "phi": [0.82], "seeds": [1]}]}}, ROOT)
    assert scenes.provenance(cfg)["seeds"] == {"shear_jam": {"D2_N32_phi0.82": [1, 2, 3], "D2_N32_phi0.8200001": [1]},
                                            "flow": {"D2_N32_phi0.82": [1]}}


def test_nested_config_overrides_are_read_as_yaml_scalars():
    """Snakemake's --config hands nested values over as strings ('0' is not of type 'number')."""
    cfg = scenes.load_scene({"scene": "smoke", "shear_jam": {"max_strain": "0.05", "min_strain": "0"},
                          "fits": {"theta_window": ["null", "1e-1"], "theta_for_table": "tail_fit"},
                          "engine": {"gap_tol": "1.0e-9"}}, ROOT)
    assert (cfg["shear_jam"]["max_strain"], cfg["shear_jam"]["min_strain"]) == (0.05, 0)
    assert cfg["fits"]["theta_window"] == [None, 0.1] and cfg["fits"]["theta_for_table"] == "tail_fit"
    assert cfg["engine"]["gap_tol"] == 1e-9
    with pytest.raises(ConfigError, match="not a finite number"):
        scenes.load_scene({"scene": "smoke", "shear_jam": {"max_strain": "nan"}}, ROOT)


def test_snakemake_takes_a_nested_config_override(tmp_path):
    """The README: any key of a scene can be overridden with --config."""
    repo = _copy_repo(tmp_path)
    proc = subprocess.run([str(SNAKEMAKE), "-n", "--config", "scene=smoke",
                           'shear_jam={"max_strain": 0.05, "min_strain": 0}'],
                          cwd=repo, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]


def _bomb(levels: int = 9, width: int = 10) -> str:
    """A YAML alias bomb: ``levels`` lists of ``width`` aliases of the one before (width**levels values)."""
    lines = ["a0: &a0 [" + ", ".join(["1"] * width) + "]"]
    lines += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]" for k in range(1, levels)]
    return "\n".join(lines) + f"\nshear_jam: *a{levels - 1}\n"


@pytest.mark.parametrize("name, content, needle", [
    ("bomb", _bomb().encode(), "more than 200000 values"),
    ("loop", b"shear_jam: &x [1, *x]\n", "contains itself"),
    ("latin", "description: caf\xe9\n".encode("latin-1"), "not UTF-8"),
    ("deep", b"shear_jam: " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested too deeply"),
    ("huge", b"description: " + b"x" * 4_000_001 + b"\n", "larger than"),
])
def test_unreadable_scene_files_are_one_line(tmp_path, name, content, needle):
    """`snakemake -n` and `jamflow plan` used to hang on an alias bomb (the finite-number walk
    expanded it) and end in a UnicodeDecodeError traceback on a file that is not UTF-8."""
    for folder in ("config", "workflow"):
        shutil.copytree(ROOT / folder, tmp_path / folder)
    (tmp_path / "config" / "scenes" / f"{name}.yaml").write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", "jamflow", "plan", "--scene", name, "--root", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jamflow: error:") and needle in lines[0], proc.stderr[-2000:]


def test_config_overrides_are_bounded_too():
    big = {"a": [list(range(1000))] * 1000}  # 10**6 values, a few objects
    with pytest.raises(ConfigError, match="config overrides: more than"):
        scenes.load_scene({"scene": "smoke", "shear_jam": big}, ROOT)
