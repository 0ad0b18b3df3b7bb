"""Requests refused in one line before any work (issue 33, sections 2 and 3): outputs that name
a directory, batch commands on a missing batch or repeated seeds, scenes that would make the
same run twice or cannot be read."""
import pytest

import jamflow.engine.packing
from jamflow.cli import main
from jamflow.core.state_file import write_states
from synthetic import soft_packing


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
