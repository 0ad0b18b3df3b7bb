"""Physics is carried in state files and scenes, not in paths: ensemble folder names are unique
by construction (phi by repr, which round-trips), a job gets the exact parameters of its scene
(looked up by name), and the tables carry phi (reached, from the state file header) beside
phi_requested (what the scene asked for)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from jamflow.core.geometry import particle_volume
from jamflow.core.provenance import provenance
from jamflow.core.state_file import write_states
from jamflow.core.table_files import write_csv, write_json
from jamflow.pipeline import aggregate, scenes
from synthetic import soft_packing

ROOT = Path(__file__).resolve().parents[1]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")

# phi values that ":g" (six significant digits) does not keep apart or rounds
TRICKY = {"shear_jam": {"ensembles": [{"dim": 3, "n": 16, "phi": 0.6449999, "seeds": [1]},
                                      {"dim": 3, "n": 16, "phi": 0.62, "seeds": [1]}]},
          "flow": {"ensembles": [{"dim": 2, "n": 32, "phi": [0.82, 0.8200001], "seeds": [1]}]}}


def test_names_are_unique_and_keep_ordinary_values():
    assert scenes.ensemble_name(3, 64, 0.62) == "D3_N64_phi0.62"  # existing results trees keep their paths
    assert scenes.ensemble_name(2, 32, 0.82) == "D2_N32_phi0.82"
    assert scenes.ensemble_name(3, 1000, 0.644) == "D3_N1000_phi0.644"
    assert scenes.ensemble_name(3, 1000, 0.6449999) == "D3_N1000_phi0.6449999"  # ":g" wrote phi0.645
    assert scenes.ensemble_name(2, 32, 0.8200001) != scenes.ensemble_name(2, 32, 0.82)
    for phi in (0.6449999, 0.8200001, 0.1 + 0.2, 0.7, 1e-5):
        name = scenes.ensemble_name(2, 32, phi)
        assert scenes.ENSEMBLE_PATTERN.fullmatch(name), name
        assert float(name.split("_phi")[1]) == phi  # the name is exact, though never read back
        assert scenes.ensemble_of(f"results/x/runs/flow/{name}/seed1.h5") == name


def test_a_job_gets_the_scenes_exact_parameters():
    cfg = scenes.load_scene({"scene": "smoke"} | TRICKY, ROOT)
    known = scenes.ensembles(cfg)
    assert len(known) == 4  # 0.82 and 0.8200001 are two ensembles
    for run in scenes.shear_jam_runs(cfg) + scenes.flow_runs(cfg):
        params = scenes.ensemble(cfg, run["ens"])
        assert params == {"dim": run["dim"], "n": run["n"], "phi": run["phi"]}
    assert {p["phi"] for p in known.values()} == {0.6449999, 0.62, 0.82, 0.8200001}
    with pytest.raises(ValueError, match="no ensemble named D2_N32_phi0.83"):
        scenes.ensemble(cfg, "D2_N32_phi0.83")


def test_workflow_jobs_run_the_scenes_phi(tmp_path):
    # the shell commands of the rules' jobs (a dry run) carry the scene's phi digit for digit
    for name in ("Snakefile", "config", "workflow", "profiles", "src"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, tmp_path / name)
    (tmp_path / "tricky.yaml").write_text(yaml.safe_dump(TRICKY))
    proc = subprocess.run([str(SNAKEMAKE), "-n", "-p", "--cores", "1", "--configfile", "tricky.yaml",
                           "--config", "scene=smoke"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text[-3000:]
    for ens, phi in (("D3_N16_phi0.6449999", "0.6449999"), ("D3_N16_phi0.62", "0.62")):
        assert f"runs/jam/{ens}/seeds1-1" in text and f"--dim 3 --n 16 --phi {phi} " in text
    for ens, phi in (("D2_N32_phi0.82", "0.82"), ("D2_N32_phi0.8200001", "0.8200001")):
        assert f"runs/flow/{ens}/seed1.h5" in text and f"--dim 2 --n 32 --phi {phi} " in text


def _state_file(path: Path, phi_requested: float, samples: bool) -> tuple[Path, float]:
    """A state file (flow samples or a final state) of a packing at phi 0.86 whose header
    says phi_requested = ``phi_requested``: (path, the header's phi)."""
    st = soft_packing(32, 2, 0.86, seed=1)
    st.attrs.update(jammed=True, jam_strain=2.5, long_enough=True, outcome="jammed")
    phi = particle_volume(st.radii, st.dim) / st.box.volume
    header = {"phi": phi, "phi_requested": phi_requested, "seed": 1}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_states(path, header, **({"samples": [st]} if samples else {"state": st}))
    return path, phi


def test_concat_runs_keeps_the_tables_phi_and_adds_phi_requested(tmp_path):
    ens = scenes.ensemble_name(2, 32, 0.8600001)
    flow_h5, _ = _state_file(tmp_path / "runs" / "flow" / ens / "seed1.h5", 0.8600001, samples=True)
    flow_csv = tmp_path / "flow" / ens / "seed1.csv"
    flow_csv.parent.mkdir(parents=True)
    # a flow table carries its header's phi (flow_snapshots); a value that is not the name's
    write_csv(flow_csv, pd.DataFrame({"phi": [0.8599999] * 2, "sample": [0, 1], "p": [1.0, 2.0]}),
              provenance(inputs=flow_h5, commit=False))
    jam_h5, jam_phi = _state_file(tmp_path / "runs" / "jam" / ens / "seeds1-1" / "seed1.h5", 0.8600001, samples=False)
    prune_csv = tmp_path / "prune" / ens / "seeds1-1" / "seed1.csv"
    prune_csv.parent.mkdir(parents=True)
    write_csv(prune_csv, pd.DataFrame({"m": [0, 1], "p": [1.0, 2.0]}), provenance(inputs=jam_h5, commit=False))

    flow = aggregate.concat_runs([flow_csv])
    assert (flow.phi == 0.8599999).all() and (flow.phi_requested == 0.8600001).all()
    assert (flow.dim == 2).all() and (flow.n == 32).all() and (flow.ens == ens).all()
    constructed = aggregate.concat_runs([prune_csv])  # no phi column: its state file's header
    assert (constructed.phi == jam_phi).all() and (constructed.phi_requested == 0.8600001).all()
    assert jam_phi != 0.8600001 and list(constructed.state) == [f"{ens}/seed1"] * 2

    # a table whose state file is gone: the scene's ensemble by name, phi unknown
    orphan = tmp_path / "prune" / ens / "seeds2-2" / "seed2.csv"
    orphan.parent.mkdir(parents=True)
    write_csv(orphan, pd.DataFrame({"m": [0]}), {"inputs": json.dumps({str(tmp_path / "gone.h5"): "0"})})
    row = aggregate.concat_runs([orphan], ensembles={ens: {"dim": 2, "n": 32, "phi": 0.8600001}}).iloc[0]
    assert row.phi_requested == 0.8600001 and row.dim == 2 and np.isnan(row.phi)


def test_run_records_and_outcomes_have_both_phis(tmp_path):
    ens = scenes.ensemble_name(2, 32, 0.8600001)
    folder = tmp_path / "runs" / "jam" / ens / "seeds1-3"
    h5, phi = _state_file(folder / "seed1.h5", 0.8600001, samples=False)
    request = {"kind": "shear-jam", "dim": 2, "n": 32, "phi_requested": 0.8600001, "seed": 1}
    ok = aggregate.run_record(h5, "shear-jam", None, request)
    assert ok["phi"] == phi and ok["phi_requested"] == 0.8600001 and ok["outcome"] == "jammed"
    failed = aggregate.run_record(folder / "seed2.h5", "shear-jam", "no packing", request | {"seed": 2})
    assert failed["phi"] is None and failed["phi_requested"] == 0.8600001 and failed["outcome"] == "failed"
    write_json(folder / "seed1.json", ok)
    write_json(folder / "seed2.json", failed)
    # an outcome written before runs recorded phi_requested: the scene's, by the ensemble's name
    write_json(folder / "seed3.json", {k: v for k, v in ok.items() if k != "phi_requested"} | {"seed": 3})
    table = aggregate.outcomes_table(sorted(folder.glob("*.json")), {ens: {"dim": 2, "n": 32, "phi": 0.8600001}})
    assert list(table.columns[:6]) == ["ens", "dim", "n", "phi", "phi_requested", "seed"]
    assert (table.phi_requested == 0.8600001).all() and (table.ens == ens).all()
    assert table.phi.iloc[0] == phi and np.isnan(table.phi.iloc[1]) and table.phi.iloc[2] == phi


def test_jamming_strains_group_on_the_requested_phi(tmp_path):
    from jamflow.cli import main

    cfg = scenes.load_scene({"scene": "smoke"} | TRICKY, ROOT)
    (tmp_path / "config.json").write_text(json.dumps(cfg))
    ens = scenes.ensemble_name(3, 16, 0.6449999)
    runs = pd.DataFrame({"ens": [ens] * 3, "dim": 3, "n": 16, "phi": [0.6449998, 0.6450000, np.nan],
                         "phi_requested": 0.6449999, "seed": [1, 2, 3], "outcome": ["jammed", "unjammed", "failed"],
                         "jam_strain": [0.5, np.nan, np.nan]})
    write_csv(tmp_path / "outcomes.csv", runs, {})
    assert main(["workflow", "jamming-strains", "--outcomes", str(tmp_path / "outcomes.csv"),
                 "--config", str(tmp_path / "config.json"),
                 "--csv", str(tmp_path / "js.csv"), "--md", str(tmp_path / "js.md")]) == 0
    table = pd.read_csv(tmp_path / "js.csv", comment="#")
    assert len(table) == 1 and list(table.columns[:4]) == ["dim", "n", "phi_requested", "phi"]
    row = table.iloc[0]
    assert row.phi_requested == 0.6449999 and row.phi == pytest.approx(0.6449999, abs=1e-12) and row.runs == 3
