"""Checkpoints checked like state files (issue 33, item 4): a checkpoint that keeps its
identity but whose arrays or entries were altered is refused in one line (exit 2) and kept,
whether its checksum was recomputed (then the state file's own checks refuse its content)
or not (then the checksum does); an unaltered one still resumes."""
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from jamflow.engine.checkpoint import _checksum
from jamflow.engine.settings import EngineConfig
from test_checkpoint import _cli, _run


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A real checkpoint: SCRIPT's shear-jam run killed after its first checkpoint, its identity
    made the command line's (resync_steps is SCRIPT's only other setting) so that _cli resumes it."""
    out = tmp_path_factory.mktemp("killed") / "run.h5"
    assert _run("shear-jam", out, 0, kill_at=1).returncode == -9
    ckpt = out.with_suffix(".h5.ckpt")
    _rewrite(ckpt, lambda arrays, meta: meta["identity"]["engine"].update(resync_steps=EngineConfig().resync_steps))
    return ckpt


def _rewrite(ckpt, edit, checksum: bool = True):
    """Apply edit(arrays, meta) to the checkpoint file; recompute its checksum unless told not to."""
    with np.load(ckpt, allow_pickle=False) as z:
        arrays = {name: z[name] for name in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    edit(arrays, meta)
    if checksum:
        meta["checksum"] = _checksum(arrays, meta)
    arrays["meta"] = np.array(json.dumps(meta))
    with open(ckpt, "wb") as fh:
        np.savez(fh, **arrays)


def _copy(killed, tmp_path):
    out = tmp_path / "run.h5"
    shutil.copy(killed, out.with_suffix(".h5.ckpt"))
    return out, out.with_suffix(".h5.ckpt")


def _set(name, value):
    def edit(arrays, meta):
        arrays[name] = value(arrays[name])
    return edit


def _negative_radius(r):
    r = r.copy()
    r[0] = -1.0
    return r


CRAFTED = {
    "negative radius": (_set("engine/radii", _negative_radius), "non-positive radii"),
    "a row of x removed": (_set("engine/x", lambda x: x[1:]), "shapes in engine state"),
    "x as int64": (_set("engine/x", lambda x: x.astype(np.int64)), "engine state x is not a 2-d float64"),
    "empty progress": (lambda arrays, meta: meta.update(progress={}), "progress holds"),
    "garbage active keys": (_set("engine/active_keys", lambda k: np.random.default_rng(1).integers(0, 10**9, k.size)),
                            "active_keys"),
    "NaN strain": (lambda arrays, meta: meta["engine"]["strain"].update(value=float("nan")), "strain = nan"),
}


@pytest.mark.parametrize("case", sorted(CRAFTED))
def test_a_crafted_checkpoint_is_refused_in_one_line_and_kept(killed, tmp_path, case):
    out, ckpt = _copy(killed, tmp_path)
    edit, why = CRAFTED[case]
    _rewrite(ckpt, edit)
    before = ckpt.read_bytes()
    res = _cli(out)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith("jamflow: error: checkpoint") and "is damaged" in res.stderr, res.stderr
    assert why in res.stderr, res.stderr
    assert not out.exists() and ckpt.read_bytes() == before


def test_an_altered_array_fails_its_checksum(killed, tmp_path):
    out, ckpt = _copy(killed, tmp_path)
    _rewrite(ckpt, _set("engine/x", lambda x: x + 1e-12), checksum=False)  # a valid configuration
    res = _cli(out)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "checksum" in res.stderr, res.stderr
    assert not out.exists() and ckpt.exists()


def test_the_unaltered_checkpoint_resumes(killed, tmp_path):
    out, ckpt = _copy(killed, tmp_path)
    res = _cli(out)
    assert res.returncode == 0, res.stderr
    assert not ckpt.exists()
    inspect = subprocess.run([sys.executable, "-m", "jamflow", "inspect", str(out)], capture_output=True, text=True)
    assert inspect.returncode == 0, inspect.stderr
