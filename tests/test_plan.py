"""jamflow plan: the cost of a scene from the measured costs, checked against hand arithmetic."""
from pathlib import Path

import pytest

from jamflow.cli import main
from jamflow.pipeline.plan import analysis_seconds, load_costs, plan, run_cost
from jamflow.pipeline.scenes import ConfigError, load_scene, shear_jam_runs

ROOT = Path(__file__).resolve().parents[1]
COSTS = {"runs": [{"dim": 3, "n": 100, "phi": 0.62, "events_per_strain": 1000.0, "ms_per_event": 2.0},
                  {"dim": 3, "n": 100, "phi": 0.64, "events_per_strain": 8000.0, "ms_per_event": 3.0}],
         "scaling": {3: {"events_exponent": 1.0, "ms_exponent": 0.5}},
         "analyses": [{"n": 100, "prune_s": 1.0, "spectra_s": 2.0, "snapshot_s": 0.5},
                      {"n": 10000, "prune_s": 100.0, "spectra_s": 2000.0, "snapshot_s": 5.0}],
         "process_start_s": 3.0}


def test_a_measured_point_is_used_as_is_and_another_n_is_scaled():
    assert run_cost(COSTS, 3, 100, 0.64) == (8000.0, 3.0, "D3 N100 phi 0.64")
    events, ms, basis = run_cost(COSTS, 3, 400, 0.625)  # nearest phi 0.62, N x 4
    assert events == pytest.approx(4000.0) and ms == pytest.approx(4.0)
    assert basis == "D3 N100 phi 0.62, scaled to N400 (phi 0.625 not measured)"
    assert analysis_seconds(COSTS, 1000, "prune_s") == pytest.approx(10.0)  # power law through 100 and 10000
    assert analysis_seconds(COSTS, 1000, "spectra_s") == pytest.approx(2.0 * 10 ** 1.5)


def test_the_stepped_engine_divides_the_cost_by_its_measured_ratio():
    costs = COSTS | {"stepped": [{"dim": 3, "n": 100, "phi": 0.62, "strain_step": 1e-3, "cost_ratio": 4.0},
                                 {"dim": 3, "n": 1000, "phi": 0.62, "strain_step": 1e-3, "cost_ratio": 8.0}]}
    events, ms, basis = run_cost(costs, 3, 100, 0.64, {"engine": "stepped", "strain_step": 1e-3})
    assert (events, ms) == (8000.0, 0.75) and "stepped 0.001: exact / 4" in basis
    assert run_cost(costs, 3, 100, 0.64, {"engine": "exact"}) == run_cost(costs, 3, 100, 0.64)
    with pytest.raises(ConfigError, match="stepped"):
        run_cost(COSTS, 3, 100, 0.64, {"engine": "stepped"})


def test_the_plan_of_a_scene_is_the_arithmetic_of_its_runs():
    cfg = load_scene({"scene": "smoke"}, ROOT)
    cfg["shear_jam"]["ensembles"] = [{"dim": 3, "n": 100, "phi": 0.64, "seeds": [1, 2, 3]}]
    cfg["flow"]["ensembles"] = [{"dim": 3, "n": 100, "phi": [0.62], "seeds": [1]}]
    table = plan(cfg, COSTS).set_index("stage")
    jam = table.loc["shear_jam (to max_strain)"]
    strain = cfg["shear_jam"]["max_strain"]
    assert jam.jobs == 3 and jam.cpu_h == pytest.approx(3 * (3.0 + 8000 * strain * 3e-3) / 3600)
    flow = table.loc["flow_run"]
    assert flow.strain_per_job == pytest.approx(cfg["flow"]["transient"] + cfg["flow"]["strain"])
    samples = round(cfg["flow"]["strain"] / cfg["flow"]["sample_every"]) + 1
    assert table.loc["flow_analysis"].cpu_h == pytest.approx((3.0 + samples * 0.5) / 3600)
    assert flow.mem_mb_per_job >= 400


def test_a_short_last_batch_costs_its_own_runs_only():
    cfg = load_scene({"scene": "smoke"}, ROOT)
    cfg["shear_jam"]["ensembles"] = [{"dim": 3, "n": 100, "phi": 0.64, "seeds": [1, 2, 3]}]
    cfg["shear_jam"]["runs_per_job"] = 2  # jobs of seeds 1-2 and 3
    cfg["flow"]["ensembles"] = [{"dim": 3, "n": 100, "phi": [0.62], "seeds": [1]}]
    jam = plan(cfg, COSTS).set_index("stage").loc["shear_jam (to max_strain)"]
    strain = cfg["shear_jam"]["max_strain"]
    assert jam.jobs == 2 and jam.cpu_h == pytest.approx((2 * 3.0 + 3 * 8000 * strain * 3e-3) / 3600)


def test_plan_command_for_every_shipped_scene(capsys):
    for scene in ("smoke", "default", "large", "paper"):
        assert main(["plan", "--scene", scene]) == 0
        first = capsys.readouterr().out.splitlines()[0]
        cfg = load_scene({"scene": scene}, ROOT)
        assert first.startswith(f"scene {scene}: ") and f"{len(shear_jam_runs(cfg))} shear-jam" in first
    assert main(["plan", "--scene", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown scene 'nope' in " + str(ROOT / "config" / "scenes") in err and "known: cluster, default" in err
    assert load_costs(ROOT / "config" / "costs.yaml")["runs"]


def test_outside_a_checkout_plan_says_where_it_looked_and_names_root(tmp_path, capsys):
    """An installed package has no config/scenes: the error names the folder it looked in and --root
    (it said "unknown scene 'paper' (known: )")."""
    assert main(["plan", "--scene", "paper", "--root", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"no scene files in {tmp_path / 'config' / 'scenes'}" in err
    assert "--root" in err
