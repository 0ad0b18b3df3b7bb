"""Outputs of the analysis layer: CSV tables with a commented provenance header
and HDF5 spectra files, both written atomically (temporary file + rename), and
the per-snapshot record of flow files (``flow_analysis``).

CSV header lines start with ``# `` (read back with ``pandas.read_csv(path,
comment="#")`` or ``read_csv_meta``); they hold the jamflow version, the input
file and its sha256, the parameters, and the units of the columns.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from jamflow.core.atomic import atomic_write, atomic_write_all
from jamflow.core.state_file import hdf5_writer


def provenance_line(meta: dict) -> str:
    """The one-line provenance footer of Markdown tables and figures: 'key=value, ...'."""
    return ", ".join(f"{k}={v}" for k, v in meta.items())


def write_csv(path, table: pd.DataFrame, meta: dict) -> Path:
    """Atomically write ``table`` as CSV preceded by ``# key: value`` lines."""
    return atomic_write(path, csv_writer(table, meta))


def csv_writer(table: pd.DataFrame, meta: dict):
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
    def fill(h5):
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
    return hdf5_writer(fill)


def write_outputs(out, spectra_out, table: pd.DataFrame, spectra: dict, meta: dict, key_col: str) -> None:
    """The CSV table, and the spectra file when ``spectra_out`` is given (keyed by
    ``key_col``): both appear, or neither (atomic_write_all)."""
    items = [(out, csv_writer(table, meta))]
    if spectra_out:
        items.append((spectra_out, _spectra_writer(spectra, meta, table.set_index(key_col))))
    atomic_write_all(items)


def read_json(path, kind=dict):
    """The object (of type ``kind``) stored in the JSON file ``path``; ValueError (one line)
    for a path that is not a regular file, text that is not JSON or nests too deep, or an
    object of another type."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: not a regular file" if path.exists() else f"{path}: no such file")
    try:
        data = json.loads(path.read_text())
    except (ValueError, RecursionError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a JSON file ({type(exc).__name__})") from None
    if not isinstance(data, kind):
        raise ValueError(f"{path}: expected a JSON {kind.__name__}, found {type(data).__name__}")
    return data


SCENE_KEYS = ("scene", "shear_jam", "flow")
"""Top-level keys of a validated scene (results/<scene>/config.json) that each part of it holds
(results/<scene>/config/<part>.json: jamflow.pipeline.scenes.config_part)."""


def read_scene_json(path) -> dict:
    """A scene's config.json or a part of it, as written by the workflow; ValueError (one line) otherwise."""
    cfg = read_json(path)
    missing = [key for key in SCENE_KEYS if key not in cfg]
    if missing:
        raise ValueError(f"{path}: not a scene's config.json (no {', '.join(missing)})")
    return cfg


def write_text(path, text: str) -> Path:
    """Atomic text write."""
    return atomic_write(path, text_writer(text))


def text_writer(text: str):
    """The ``write(tmp)`` of an atomic text write."""
    return lambda tmp: Path(tmp).write_text(text)


def json_writer(data):
    """The ``write(tmp)`` of an atomic JSON write (NaN written as null, keys sorted)."""
    return text_writer(json.dumps(_clean(data), indent=2, sort_keys=True))


def write_json(path, data) -> Path:
    """Atomic JSON write (NaN written as null)."""
    return atomic_write(path, json_writer(data))


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.generic,)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "as_dict"):
        return _clean(obj.as_dict())
    return obj


def read_table(path) -> pd.DataFrame:
    """A CSV written by write_csv; empty DataFrame for an empty table."""
    try:
        return read_csv_meta(path)[0]
    except pd.errors.EmptyDataError:
        return pd.DataFrame()
