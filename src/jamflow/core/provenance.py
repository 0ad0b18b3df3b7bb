"""Where an output came from: the one provenance record written into the header of every
table, state summary and benchmark (jamflow version; the git commit of the checkout; the
sha256 of a config and of input files; parameters and units)."""
from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

from jamflow import __version__

CODE_ROOT = Path(__file__).resolve().parents[3]
"""The checkout holding src/jamflow (its git commit is recorded)."""

UNITS = ("d = 1 (small diameter), xi0 = 1, gammadot = 1; p = p_p d^(D-2)/(gammadot xi0), "
         "sigma = eta = -<gamma|f>/Omega, mu = sigma/p; omega_min2 = lowest eigenvalue of N = T^t T "
         "(dimensionless); f0~ normalised to ||f0~|| = 1; delta_z = z_c - z with z_c = 2(D(N'-1)+1)/N'")


def config_hash(cfg: dict) -> str:
    """sha256 (first 16 hex digits) of the canonical JSON of a config."""
    return hashlib.sha256(json.dumps(cfg, sort_keys=True, default=str).encode()).hexdigest()[:16]


def git_commit(root=CODE_ROOT) -> str:
    """HEAD of the checkout at root, with '-dirty' when tracked files changed; 'unknown' outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return head + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def provenance(config: dict | None = None, inputs=(), params: dict | None = None, commit: bool = True) -> dict:
    """The record: jamflow_version; git_commit (when ``commit``); config_hash of ``config``;
    inputs (JSON: path -> sha256) of the input files; params (JSON) and units when
    ``params`` is given. Values are strings (header lines), except none."""
    out = {"jamflow_version": __version__}
    if commit:
        out["git_commit"] = git_commit()
    if config is not None:
        out["config_hash"] = config_hash(config)
    inputs = [inputs] if isinstance(inputs, (str, Path)) else list(inputs)
    if inputs:
        out["inputs"] = json.dumps({str(p): file_sha256(p) for p in inputs})
    if params is not None:
        out["params"] = json.dumps(params, default=str)
        out["units"] = UNITS
    return out
