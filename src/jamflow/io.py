"""The jamflow state file (HDF5, format ``jamflow-state/1``), one file per run.

Layout::

    /                attrs: format, dim, n, phi, seed, jamflow_version, (more)
    /state           datasets positions (N, D), radii (N,), box (D,);
                     attrs strain, le_offset, (more)
    /state/contacts  datasets pairs (Nc, 2) int64 (i < j, unique), forces (Nc,)
    /samples/<k>     flow snapshots, same layout as /state

Files are written to a temporary file in the target directory and renamed, so a
crash never leaves a half-written file under the final name. Readers check the
format and the shapes and raise StateFileError with one clear line.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .geometry import Box
from .network import check_pairs

FORMAT = "jamflow-state/1"


class StateFileError(ValueError):
    """A file that is not a valid jamflow state file."""


@dataclass
class State:
    """One configuration: positions (N, D) in the primary box, radii (N,),
    box (with strain), contact pairs (Nc, 2), forces (Nc,) and free-form attrs."""

    positions: np.ndarray
    radii: np.ndarray
    box: Box
    pairs: np.ndarray
    forces: np.ndarray
    attrs: dict = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return self.box.dim

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])


def _to_attr(value):
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if value is None:
        return "none"
    return value


def _write_group(group: h5py.Group, state: State) -> None:
    group.create_dataset("positions", data=np.asarray(state.positions, dtype=np.float64))
    group.create_dataset("radii", data=np.asarray(state.radii, dtype=np.float64))
    group.create_dataset("box", data=state.box.lengths)
    group.attrs["strain"] = state.box.strain
    group.attrs["le_offset"] = state.box.le_offset
    for key, value in state.attrs.items():
        group.attrs[key] = _to_attr(value)
    contacts = group.create_group("contacts")
    contacts.create_dataset("pairs", data=np.asarray(state.pairs, dtype=np.int64).reshape(-1, 2))
    contacts.create_dataset("forces", data=np.asarray(state.forces, dtype=np.float64).ravel())


def atomic_write(path, write) -> Path:
    """Create ``path`` atomically: ``write(tmp)`` fills a temporary file in the
    same directory, which is then renamed to ``path``. On any failure the
    temporary file is removed and nothing appears under ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_states(path, header: dict, state: State | None = None, samples: list[State] | None = None,
                 tables: dict | None = None) -> Path:
    """Atomically write a state file.

    header: root attrs (must include phi and seed; dim and n are taken from the
    states). state: written to /state. samples: written to /samples/<k>.
    tables: extra datasets {name: array} under /tables (e.g. a time series).
    """
    first = state if state is not None else (samples[0] if samples else None)
    if first is None:
        raise ValueError("nothing to write: give a state or samples")

    def write(tmp):
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = FORMAT
            h5.attrs["dim"] = first.dim
            h5.attrs["n"] = first.n
            h5.attrs["jamflow_version"] = __version__
            for key, value in header.items():
                h5.attrs[key] = _to_attr(value)
            if state is not None:
                _write_group(h5.create_group("state"), state)
            if samples:
                grp = h5.create_group("samples")
                grp.attrs["count"] = len(samples)
                for k, sample in enumerate(samples):
                    _write_group(grp.create_group(str(k)), sample)
            for name, values in (tables or {}).items():
                h5.create_dataset(f"tables/{name}", data=np.asarray(values))

    return atomic_write(path, write)


def _decode(value):
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _fail(path, why) -> StateFileError:
    return StateFileError(f"{path}: not a valid jamflow state file ({why})")


def _read_group(path, group: h5py.Group, dim: int, n: int) -> State:
    try:
        positions = group["positions"][()]
        radii = group["radii"][()]
        lengths = group["box"][()]
        pairs = group["contacts/pairs"][()]
        forces = group["contacts/forces"][()]
        strain = float(group.attrs["strain"])
    except KeyError as exc:
        raise _fail(path, f"missing {exc.args[0] if exc.args else 'entry'} in {group.name}") from None
    if positions.shape != (n, dim) or radii.shape != (n,) or lengths.shape != (dim,):
        raise _fail(path, f"shapes in {group.name} do not match n={n}, dim={dim}")
    for name, arr in (("positions", positions), ("radii", radii), ("box", lengths), ("forces", forces)):
        if not np.all(np.isfinite(arr)):
            raise _fail(path, f"non-finite values in {group.name}/{name}")
    if np.any(radii <= 0):
        raise _fail(path, f"non-positive radii in {group.name}")
    try:
        pairs = check_pairs(pairs, n)
    except ValueError as exc:
        raise _fail(path, f"{group.name}/contacts: {exc}") from None
    if forces.shape != (pairs.shape[0],):
        raise _fail(path, f"{group.name}/contacts/forces has shape {forces.shape}, expected ({pairs.shape[0]},)")
    try:
        box = Box(lengths, strain)
    except ValueError as exc:
        raise _fail(path, str(exc)) from None
    if np.any(positions < 0) or np.any(positions >= lengths):
        raise _fail(path, f"positions in {group.name} lie outside the primary box")
    attrs = {k: _decode(v) for k, v in group.attrs.items() if k not in ("strain", "le_offset")}
    return State(positions=positions, radii=radii, box=box, pairs=pairs, forces=forces, attrs=attrs)


def _open(path):
    path = Path(path)
    if not path.is_file():
        raise StateFileError(f"{path}: no such file" if not path.exists() else f"{path}: not a regular file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise _fail(path, "not readable as HDF5, truncated or foreign") from None


def read_header(path) -> dict:
    """Root attributes of a state file, validated."""
    with _open(path) as h5:
        return _header(path, h5)


def _header(path, h5) -> dict:
    header = {k: _decode(v) for k, v in h5.attrs.items()}
    if header.get("format") != FORMAT:
        raise _fail(path, f"format is {header.get('format')!r}, expected {FORMAT!r}")
    for key in ("dim", "n", "phi", "seed"):
        if key not in header:
            raise _fail(path, f"root attribute {key!r} missing")
    if header["dim"] not in (2, 3):
        raise _fail(path, f"dim = {header['dim']}")
    return header


def read_state(path, group: str = "state") -> tuple[dict, State]:
    """(header, State) of the group ``state`` or ``samples/<k>``."""
    with _open(path) as h5:
        header = _header(path, h5)
        if group not in h5:
            raise _fail(path, f"no group /{group}")
        return header, _read_group(path, h5[group], int(header["dim"]), int(header["n"]))


def read_samples(path) -> tuple[dict, list[State]]:
    """(header, [State, ...]) of all /samples/<k>, in order."""
    with _open(path) as h5:
        header = _header(path, h5)
        if "samples" not in h5:
            return header, []
        grp = h5["samples"]
        keys = sorted(grp.keys(), key=int)
        return header, [_read_group(path, grp[k], int(header["dim"]), int(header["n"])) for k in keys]


def read_table(path, name: str) -> np.ndarray | None:
    """Dataset /tables/<name>, or None when absent."""
    with _open(path) as h5:
        _header(path, h5)
        key = f"tables/{name}"
        return h5[key][()] if key in h5 else None
