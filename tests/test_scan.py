"""jamflow scan: the outcome fractions per phi, each run the same as `jamflow shear-jam`'s."""
import pandas as pd
import pytest

from jamflow.cli import main
from jamflow.core.state_file import read_state
from jamflow.pipeline.scan import jamming_scan, scan_summary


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


def test_summary_fractions():
    runs = pd.DataFrame({"phi": [0.8] * 4, "outcome": ["jammed", "jammed_early", "unjammed", "jammed"],
                         "jam_strain": [2.5, 0.3, float("nan"), 3.0]})
    row = scan_summary(runs).iloc[0]
    assert (row.fraction_jammed, row.fraction_jammed_early, row.fraction_unjammed) == (0.5, 0.25, 0.25)
    assert row.jam_strains == "0.3;2.5;3"


def test_scan_refuses_bad_requests():
    with pytest.raises(ValueError, match="phi"):
        jamming_scan(2, 16, [1.5], [1], 0.0, 1.0)
    assert main(["scan", "--dim", "2", "--n", "16", "--phi", "nan", "--seeds", "1", "--max-strain", "1",
                 "--out", "x.csv"]) == 2
