"""One source of bounds (issue 33 section 1): what the scene schema used to accept and the
command line refuse, and the other way round, is now refused by both, in one line, before any work."""
import shutil
from pathlib import Path

import pytest
import yaml

import jamflow.engine.packing
from jamflow.cli import main
from jamflow.core.errors import ConfigError
from jamflow.pipeline.scenes import load_scene

ROOT = Path(__file__).resolve().parents[1]
RUN = ["--dim", "2", "--n", "16", "--phi", "0.8", "--seed", "1"]


@pytest.fixture
def no_run(monkeypatch):
    """A run that starts fails the test: every refusal here comes before the work."""
    def refuse(*args, **kwargs):
        raise AssertionError("the run started before its request was checked")

    monkeypatch.setattr(jamflow.engine.packing, "isotropic_packing", refuse)


@pytest.mark.parametrize("argv, needle", [
    (["shear-jam", *RUN, "--min-strain", "0", "--max-strain", "0.05", "--gap-tol", "10"], "gap_tol = 10"),
    (["shear-jam", *RUN, "--overlap-tol", "1e300"], "overlap_tol = 1e300"),
    (["shear-jam", *RUN, "--min-strain", "0.1", "--max-strain", "0.05"], "min_strain (0.1) must be below"),
    (["shear-jam", "--dim", "2", "--n", "1000000000", "--phi", "0.8", "--seed", "1"], "n = 1000000000"),
    (["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.0005", "--seed", "1"], "phi = 0.0005"),
    (["flow", *RUN, "--strain", "0.1", "--sample-every", "0.5"], "sample_every (0.5) must be at most strain"),
    (["scan", *RUN[:6], "--seeds", "1", "--max-strain", "1", "--jobs", "0"], "jobs = 0"),
    (["scan", *RUN[:6], "--seeds", "1", "--max-strain", "1", "--jobs", "-1"], "jobs = -1"),
    (["scan", *RUN[:6], "--seeds", "1", "--min-strain", "0.1", "--max-strain", "0.05"], "must be below"),
    (["workflow", "jam-batch", *RUN[:6], "--seeds", "1", "--dir", "{tmp}/b", "--min-strain", "3", "--max-strain",
      "1"], "must be below"),
])
def test_cli_refuses_what_scenes_refuse(tmp_path, capsys, no_run, argv, needle):
    out = ["--out", str(tmp_path / ("o.csv" if argv[0] == "scan" else "o.h5"))] if argv[0] != "workflow" else []
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv] + out) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jamflow: error:") and needle in err[0], err
    assert list(tmp_path.iterdir()) == []


def _ensemble(**kw):
    return {"ensembles": [{"dim": 2, "n": 32, "phi": 0.82, "seeds": [1]} | kw]}


@pytest.mark.parametrize("override, needle", [
    ({"shear_jam": _ensemble(n=10**9)}, "ensembles/0/n"),
    ({"shear_jam": _ensemble(phi=0.0005)}, "ensembles/0/phi"),
    ({"shear_jam": _ensemble(phi=1e-5)}, "ensembles/0/phi"),
    ({"flow": {"ensembles": [{"dim": 2, "n": 10**9, "phi": [0.7], "seeds": [1]}]}}, "flow/ensembles/0/n"),
    ({"flow": {"sample_every": 1e-7}}, "more snapshots than a run keeps"),
    ({"spectra": {"delta_z": [7.0]}}, "spectra/delta_z/0"),
    ({"spectra": {"omega_grid": {"lo": 1e-4, "hi": 3.0, "n_bins": 10**12}}}, "omega_grid/n_bins"),
    ({"spectra": {"p_bins": 10**12}}, "spectra/p_bins"),
    ({"fits": {"n_boot": 10**12}}, "fits/n_boot"),
    ({"engine": {"gap_tol": 10}}, "gap_tol"),
    ({"engine": {"overlap_tol": 1e300}}, "overlap_tol"),
    ({"prune": {"singular_tol": 1.0}}, "prune/singular_tol"),
    ({"prune": {"delta_z_max": 7.0}}, "prune/delta_z_max"),
    ({"shear_jam": {"max_strain": 1e9}}, "shear_jam/max_strain"),
])
def test_scene_refuses_what_the_cli_refuses(override, needle):
    with pytest.raises(ConfigError) as exc:
        load_scene({"scene": "smoke", **override}, ROOT)
    msg = str(exc.value)
    assert "\n" not in msg and needle in msg and "smoke.yaml" in msg, msg


def test_scene_gets_the_documented_prune_defaults(tmp_path):
    """config/README.md gave prune.delta_z_max a default of 1 that the schema lacked (a scene
    omitting it failed in prune.smk); singular_tol was in neither."""
    for name in ("config", "workflow"):
        shutil.copytree(ROOT / name, tmp_path / name)
    scene = yaml.safe_load((ROOT / "config" / "scenes" / "smoke.yaml").read_text())
    scene["prune"] = {"m_dense": 5}
    (tmp_path / "config" / "scenes" / "bare.yaml").write_text(yaml.safe_dump(scene))
    cfg = load_scene({"scene": "bare"}, tmp_path)
    assert cfg["prune"]["delta_z_max"] == 1.0 and cfg["prune"]["singular_tol"] == 1e-12
