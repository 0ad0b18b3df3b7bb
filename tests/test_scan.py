"""jamflow scan: the outcome fractions per phi, each run the same as `jamflow shear-jam`'s."""
import pandas as pd
import pytest

from jamflow.analysis.jamming_strains import outcome_fractions, wilson_interval
from jamflow.cli import main
from jamflow.core.state_file import read_state
from jamflow.pipeline.scan import jamming_scan
from processes import wait_for_children, wait_until_gone


def test_scan_agrees_with_shear_jam_runs(tmp_path, capsys):
    assert main(["scan", "--dim", "2", "--n", "16", "--phi", "0.82", "--seeds", "1,2", "--min-strain", "0.1",
                 "--max-strain", "0.5", "--out", str(tmp_path / "scan.csv")]) == 0
    runs = pd.read_csv(tmp_path / "scan.csv", comment="#").set_index("seed")
    assert "fraction_jammed_early" in capsys.readouterr().out
    for seed in (1, 2):
        out = tmp_path / f"s{seed}.h5"
        assert main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.82", "--seed", str(seed), "--min-strain",
                     "0.1", "--max-strain", "0.5", "--out", str(out)]) == 0
        _, state = read_state(out)
        assert runs.loc[seed, "outcome"] == state.attrs["outcome"]
        if state.attrs["jammed"]:
            assert runs.loc[seed, "jam_strain"] == state.attrs["jam_strain"]  # the same trajectory, bit for bit


def test_outcome_fractions_per_system():
    runs = pd.DataFrame({"dim": [3] * 5 + [2], "n": [64] * 5 + [32], "phi": [0.62] * 5 + [0.8],
                         "outcome": ["jammed", "jammed_early", "unjammed", "jammed", "failed", "unjammed"],
                         "jam_strain": [2.5, 0.3, float("nan"), 3.0, float("nan"), float("nan")]})
    table = outcome_fractions(runs).set_index("dim")
    row = table.loc[3]
    assert (row.runs, row.count_jammed, row.count_jammed_early, row.count_unjammed, row.count_failed) == (5, 2, 1, 1, 1)
    assert (row.fraction_jammed, row.fraction_failed) == (0.4, 0.2)
    assert row.jam_strains == "0.3;2.5;3" and row.jam_strain_median == 2.75  # of the jams after min_strain
    assert (row.jammed_ci_low, row.jammed_ci_high) == wilson_interval(2, 5)
    assert table.loc[2].fraction_unjammed == 1.0 and table.loc[2].jam_strains == ""
    assert outcome_fractions(runs, by=("phi",)).runs.tolist() == [5, 1]
    with pytest.raises(ValueError, match="unknown run outcome"):
        outcome_fractions(runs.assign(outcome="jamed"))
    with pytest.raises(ValueError, match="every run must name its system"):
        outcome_fractions(runs.assign(phi=[0.62] * 5 + [float("nan")]))


def test_wilson_interval_values():
    # Wilson (1927): 2 of 4 at 95 %: 0.5 -+ 1.96 sqrt(1 + 0.9604) / 7.8416
    lo, hi = wilson_interval(2, 4)
    assert abs(lo - 0.1500) < 1e-4 and abs(hi - 0.8500) < 1e-4
    assert wilson_interval(0, 10)[0] == 0.0 and abs(wilson_interval(0, 10)[1] - 0.2775) < 1e-4
    assert wilson_interval(0, 0) == (0.0, 1.0)
    for n in range(1, 201):  # the interval contains the fraction, also where rounding would put 1 outside
        assert wilson_interval(n, n)[1] == 1.0 and wilson_interval(0, n)[0] == 0.0
        lo, hi = wilson_interval(n // 3, n)
        assert lo <= (n // 3) / n <= hi


def test_a_failed_run_is_recorded_and_the_scan_goes_on(monkeypatch):
    import jamflow.engine.protocols as protocols
    from jamflow.core.errors import EngineError

    def fail(sim, *args, **kwargs):
        if sim.n == 16:  # every run of this scan fails in the engine
            raise EngineError("closing the jammed contacts made an overlap of 1.3e-06 d")

    monkeypatch.setattr(protocols, "shear_to_jam", fail)  # the pool's forked workers inherit it
    runs = jamming_scan(2, 16, [0.82], [1, 2], 0.1, 0.5, log=lambda line: None)
    assert runs.outcome.tolist() == ["failed", "failed"]
    assert runs.error.str.contains("EngineError: closing").all()
    assert outcome_fractions(runs, by=("phi",)).fraction_failed.tolist() == [1.0]


def test_scan_refuses_bad_requests():
    with pytest.raises(ValueError, match="phi"):
        jamming_scan(2, 16, [1.5], [1], 0.0, 1.0)
    assert main(["scan", "--dim", "2", "--n", "16", "--phi", "nan", "--seeds", "1", "--max-strain", "1",
                 "--out", "x.csv"]) == 2


def test_a_stopped_scan_stops_its_workers(tmp_path):
    """SIGTERM to `jamflow scan` ends it and its workers within seconds (it used to wait for
    the running runs to end), exit 128 + 15, no traceback."""
    import signal
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "jamflow", "scan", "--dim", "3", "--n", "64", "--phi", "0.58", "--seeds", "1,2",
           "--min-strain", "0", "--max-strain", "50", "--jobs", "2", "--out", str(tmp_path / "s.csv")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    children = wait_for_children(proc, 2)  # the pool is up (a 5 s sleep assumed an idle machine)
    assert len(children) == 2, children
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)  # seconds when idle; a full run would be minutes
    assert proc.returncode == 128 + signal.SIGTERM
    assert "Traceback" not in err, err
    assert wait_until_gone(children) == [], "workers left running"
    assert not (tmp_path / "s.csv").exists()
