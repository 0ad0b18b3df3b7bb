"""Outputs of the analysis layer: CSV tables with a commented provenance header
and HDF5 spectra files, both written atomically (temporary file + rename), and
the per-snapshot record of flow files (``flow_analysis``).

CSV header lines start with ``# `` (read back with ``pandas.read_csv(path,
comment="#")`` or ``read_csv_meta``); they hold the jamflow version, the input
file and its sha256, the parameters, and the units of the columns.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from . import __version__
from .io import StateFileError, atomic_write, atomic_write_all, read_header, read_samples
from .network import build_network, coordination, stress
from .prune import SINGULAR_TOL, analyze_operator

UNITS = ("d = 1 (small diameter), xi0 = 1, gammadot = 1; p = p_p d^(D-2)/(gammadot xi0), "
         "sigma = eta = -<gamma|f>/Omega, mu = sigma/p; omega_min2 = lowest eigenvalue of N = T^t T "
         "(dimensionless); f0~ normalised to ||f0~|| = 1; delta_z = z_c - z with z_c = 2(D(N'-1)+1)/N'")


def provenance(inputs, params: dict) -> dict:
    """jamflow version, input paths with sha256, parameters (JSON) and units."""
    inputs = [inputs] if isinstance(inputs, (str, Path)) else list(inputs)
    sums = {}
    for path in inputs:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        sums[str(path)] = h.hexdigest()
    return {"jamflow_version": __version__, "inputs": json.dumps(sums), "params": json.dumps(params, default=str),
            "units": UNITS}


def write_csv(path, table: pd.DataFrame, meta: dict) -> Path:
    """Atomically write ``table`` as CSV preceded by ``# key: value`` lines."""
    return atomic_write(path, _csv_writer(table, meta))


def _csv_writer(table: pd.DataFrame, meta: dict):
    def write(tmp):
        with open(tmp, "w") as fh:
            for key, value in meta.items():
                fh.write(f"# {key}: {str(value).replace(chr(10), ' ')}\n")
            table.to_csv(fh, index=False, float_format="%.17g")
    return write


def read_csv_meta(path) -> tuple[pd.DataFrame, dict]:
    """(table, header dict) of a file written by ``write_csv``."""
    meta = {}
    with open(path) as fh:
        for line in fh:
            if not line.startswith("# "):
                break
            key, _, value = line[2:].partition(": ")
            meta[key] = value.rstrip("\n")
    return pd.read_csv(path, comment="#"), meta


def write_spectra(path, spectra: dict, meta: dict, table: pd.DataFrame | None = None) -> Path:
    """Atomically write a spectra file (see _spectra_writer)."""
    return atomic_write(path, _spectra_writer(spectra, meta, table))


def _spectra_writer(spectra: dict, meta: dict, table: pd.DataFrame | None):
    """The writer of a spectra file: /spectra/<key> eigenvalue arrays (ascending,
    eigenvalues of N) with root attrs ``meta``; each dataset gets the table row's p,
    delta_z, omega_min2 as attrs when ``table`` (indexed by the same keys) is given."""
    def write(tmp):
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = "jamflow-spectra/1"
            for key, value in meta.items():
                h5.attrs[key] = value
            grp = h5.create_group("spectra")
            for key, lam in spectra.items():
                ds = grp.create_dataset(str(key), data=np.asarray(lam, dtype=np.float64))
                if table is not None and key in table.index:
                    for col in ("p", "delta_z", "omega_min2", "singular"):
                        if col in table.columns:
                            ds.attrs[col] = table.loc[key, col]
    return write


def write_outputs(out, spectra_out, table: pd.DataFrame, spectra: dict, meta: dict, key_col: str) -> None:
    """The CSV table, and the spectra file when ``spectra_out`` is given (keyed by
    ``key_col``): both appear, or neither (atomic_write_all)."""
    items = [(out, _csv_writer(table, meta))]
    if spectra_out:
        items.append((spectra_out, _spectra_writer(spectra, meta, table.set_index(key_col))))
    atomic_write_all(items)


def flow_analysis(path, spectra_every: int = 0, force_tol: float = 1e-12,
                  singular_tol: float = SINGULAR_TOL) -> tuple[pd.DataFrame, dict]:
    """One record per /samples/<k> of a flow file, like a pruning row.

    The operator is built on all force-bearing contacts (f > force_tol max f);
    rattlers are excluded from z, z_c, delta z only (physics.md §2; removing them
    from N would change f = -N^-1 gamma, and in flow the iterative removal can
    cascade through most of a hypostatic network). Columns:
    sample, strain, p (from the LCP forces), mu, sigma, z, z_c, delta_z, N_prime,
    then the ``analyze_operator`` record with p_N = -<r|N^-1|gamma>/(D Omega)
    (must equal p when the LCP active set is exactly the force-bearing set),
    sample attrs p, z, mu as attr_p, attr_z, attr_mu. Spectra (dense) every
    ``spectra_every`` samples (0: none).
    """
    header = read_header(path)
    _, samples = read_samples(path)
    if not samples:
        raise StateFileError(f"{path}: no flow snapshots (/samples); is it a shear-jam file?")
    rows, spectra = [], {}
    for k, st in enumerate(samples):
        f = np.asarray(st.forces, dtype=np.float64)
        bearing = f > force_tol * (f.max() if f.size else 0.0)
        pairs = st.pairs[bearing]
        net = build_network(st.positions, pairs, st.box)
        coord = coordination(pairs, st.n, st.dim)
        s = stress(build_network(st.positions, st.pairs, st.box), f)
        row = {"sample": k, "strain": st.box.strain, "p": s.p, "mu": s.mu, "sigma": s.sigma, "z": coord.z,
               "z_c": coord.z_c, "delta_z": coord.delta_z, "N_prime": coord.n_nonrattlers}
        want = bool(spectra_every) and k % spectra_every == 0
        if net.n_contacts:
            rec, _ = analyze_operator(net.T(), net.dist, net.gamma, st.box.volume, st.dim, singular_tol,
                                      want_spectrum=want)
            if want:
                spectra[k] = rec.pop("spectrum")
            rec["p_N"] = rec.pop("p")
            rec.pop("sigma"), rec.pop("mu")
            row.update(rec)
        row.update({f"attr_{a}": st.attrs[a] for a in ("p", "z", "mu") if a in st.attrs})
        rows.append(row)
    table = pd.DataFrame(rows)
    table.insert(0, "phi", header.get("phi"))
    return table, spectra
