"""The jamflow state file (HDF5, format ``jamflow-state/1``), one file per run.

Layout::

    /                attrs: format, dim, n, phi, seed, jamflow_version, (more)
    /state           datasets positions (N, D), radii (N,), box (D,);
                     attrs strain, le_offset, (more)
    /state/contacts  datasets pairs (Nc, 2) int64 (i < j, unique), forces (Nc,)
    /samples/<k>     flow snapshots, same layout as /state

Files are written atomically (jamflow.core.atomic): a crash never leaves a
half-written file under the final name. Readers check the format and the shapes
and raise StateFileError with one clear line.
"""
from __future__ import annotations

import io
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from jamflow import __version__
from jamflow.core.atomic import atomic_write
from jamflow.core.errors import GeometryError, StateFileError
from jamflow.core.geometry import Box, max_overlap, particle_volume, separations
from jamflow.core.network import check_pairs

FORMAT = "jamflow-state/1"
# A file written by the engine (root attr engine_overlap_tol) is refused when its particles
# overlap by more than this many times that tolerance (the engine aborts at 1x).
OVERLAP_SLACK = 2.0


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


def hdf5_writer(fill):
    """The ``write(tmp)`` of an atomic write of an HDF5 file whose content ``fill(h5)`` makes:
    the file is built in memory and its bytes written to ``tmp`` in one go, so that a full
    disk or a failing device is an OSError from that write (one line; the temporary is
    removed), never an error inside HDF5's close, which can crash the interpreter."""
    def write(tmp):
        image = io.BytesIO()
        with h5py.File(image, "w") as h5:
            fill(h5)
        with open(tmp, "wb") as fh:
            fh.write(image.getbuffer())
    return write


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

    def fill(h5):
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

    return atomic_write(path, hdf5_writer(fill))


def _decode(value):
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _fail(path, why) -> StateFileError:
    return StateFileError(f"{path}: not a valid jamflow state file ({why})")


def _read_group(path, group: h5py.Group, header: dict) -> State:
    if not isinstance(group, h5py.Group):
        raise _fail(path, f"{group.name} is not a group")
    try:
        arrays = {name: group[key][()] for name, key in (("positions", "positions"), ("radii", "radii"),
                                                          ("box", "box"), ("pairs", "contacts/pairs"),
                                                          ("forces", "contacts/forces"))}
        strain = group.attrs["strain"]
    except KeyError as exc:
        raise _fail(path, f"missing {exc.args[0] if exc.args else 'entry'} in {group.name}") from None
    except (TypeError, AttributeError):  # a group where a dataset belongs
        raise _fail(path, f"{group.name} holds a group where a dataset belongs") from None
    attrs = {k: _decode(v) for k, v in group.attrs.items() if k not in ("strain", "le_offset")}
    return check_configuration(lambda why: _fail(path, why), group.name, arrays, strain, attrs, header)


def check_configuration(fail, where: str, arrays: dict, strain, attrs: dict, header: dict) -> State:
    """The State of one configuration, checked as a state file's group ``where`` is: ``arrays``
    positions, radii, box (lengths), pairs, forces numeric of the shapes header's n and dim
    give, finite, radii > 0, valid unique pairs with one force each, a valid box (``strain``),
    positions in the primary box, no coincident contact (nor, with header engine_overlap_tol,
    overlaps beyond OVERLAP_SLACK times it), the packing fraction header phi, a boolean attrs
    jammed and non-negative forces (not all zero when jammed). ``fail(why)`` makes the
    exception raised (one line)."""
    dim, n = header["dim"], header["n"]
    for name, arr in arrays.items():
        if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
            raise fail(f"{where}/{name} is not a numeric array")
    positions, radii, lengths, pairs, forces = (arrays[k] for k in ("positions", "radii", "box", "pairs", "forces"))
    try:
        strain = float(strain)
    except (TypeError, ValueError):
        raise fail(f"{where} attribute strain = {strain!r} is not a number") from None
    if positions.shape != (n, dim) or radii.shape != (n,) or lengths.shape != (dim,):
        raise fail(f"shapes in {where} do not match n={n}, dim={dim}")
    for name, arr in (("positions", positions), ("radii", radii), ("box", lengths), ("forces", forces)):
        if not np.all(np.isfinite(arr)):
            raise fail(f"non-finite values in {where}/{name}")
    if np.any(radii <= 0):
        raise fail(f"non-positive radii in {where}")
    try:
        pairs = check_pairs(pairs, n)
    except ValueError as exc:
        raise fail(f"{where}/contacts: {exc}") from None
    if forces.shape != (pairs.shape[0],):
        raise fail(f"{where}/contacts/forces has shape {forces.shape}, expected ({pairs.shape[0]},)")
    try:
        box = Box(lengths, strain)
    except ValueError as exc:
        raise fail(str(exc)) from None
    if np.any(positions < 0) or np.any(positions >= lengths):
        raise fail(f"positions in {where} lie outside the primary box")
    _check_overlaps(fail, where, positions.astype(np.float64), radii.astype(np.float64), box, pairs, header)
    _check_phi(fail, where, radii.astype(np.float64), box, header["phi"])
    if not isinstance(attrs.get("jammed", False), bool):
        raise fail(f"{where} attribute jammed = {attrs['jammed']!r} is not a boolean")
    _check_forces(fail, where, np.asarray(forces, dtype=np.float64), attrs.get("jammed", False))
    return State(positions=positions, radii=radii, box=box, pairs=pairs, forces=forces, attrs=attrs)


PHI_RTOL = 1e-6
"""The header's phi and the packing fraction of the particles and box it describes agree
to this relative tolerance (both are written from the same packing)."""

NEGATIVE_FORCE_RTOL = 1e-12
"""Contact forces are repulsive: none may be below -this x the largest (rounding of a null
vector's normalisation)."""


def _check_phi(fail, where, radii, box, phi) -> None:
    """The header's phi must be the packing fraction of the particles in the box."""
    actual = particle_volume(radii, box.dim) / box.volume
    if abs(actual - phi) > PHI_RTOL * actual:
        raise fail(f"header phi = {phi:g} but the particles of {where} fill phi = {actual:.6g} of the box")


def _check_forces(fail, where, forces, jammed: bool) -> None:
    """Contact forces are non-negative (to NEGATIVE_FORCE_RTOL); a jammed state's self-stress
    is not all zero."""
    top = float(np.abs(forces).max()) if forces.size else 0.0
    if forces.size and forces.min() < -NEGATIVE_FORCE_RTOL * top:
        raise fail(f"negative contact force {forces.min():.3g} in {where} (forces are repulsive, f >= 0)")
    if jammed and top == 0.0:
        raise fail(f"the jammed state {where} carries no force (its self-stress is zero)")


def _check_overlaps(fail, where, positions, radii, box, pairs, header) -> None:
    """Contacts of zero length are refused in every file; a file written by the engine
    (root attr engine_overlap_tol) must also respect its own overlap tolerance."""
    if pairs.shape[0]:
        r = separations(positions, pairs, box)
        zero = np.flatnonzero(np.einsum("ij,ij->i", r, r) == 0.0)
        if zero.size:
            i, j = pairs[zero[0]]
            raise fail(f"particles {i} and {j} of contact {zero[0]} in {where} coincide")
    tol = header.get("engine_overlap_tol")
    if isinstance(tol, (int, float)) and not isinstance(tol, bool) and tol > 0:
        try:
            overlap = max_overlap(positions, radii, box)
        except GeometryError as exc:
            raise fail(f"{where}: {exc}") from None
        if overlap > OVERLAP_SLACK * tol:
            raise fail(f"particles in {where} overlap by {overlap:.3g} d, beyond the engine's "
                              f"overlap_tol {tol:g}")


def _open(path):
    path = Path(path)
    if not path.is_file():
        raise StateFileError(f"{path}: no such file" if not path.exists() else f"{path}: not a regular file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise _fail(path, "not readable as HDF5, truncated or foreign") from None


@contextmanager
def _reading(path):
    """Open ``path``; HDF5 errors while reading (corrupt metadata or chunks) become StateFileError."""
    try:
        with _open(path) as h5:
            yield h5
    except (OSError, RuntimeError, KeyError) as exc:
        raise _fail(path, f"corrupt HDF5 content: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") \
            from None


def read_header(path) -> dict:
    """Root attributes of a state file, validated."""
    with _reading(path) as h5:
        return _header(path, h5)


def _header(path, h5) -> dict:
    header = {k: _decode(v) for k, v in h5.attrs.items()}
    if header.get("format") != FORMAT:
        raise _fail(path, f"format is {header.get('format')!r}, expected {FORMAT!r}")
    for key in ("dim", "n", "phi", "seed"):
        if key not in header:
            raise _fail(path, f"root attribute {key!r} missing")
    if not isinstance(header["dim"], int) or header["dim"] not in (2, 3):
        raise _fail(path, f"dim = {header['dim']!r}")
    if not isinstance(header["n"], int) or isinstance(header["n"], bool) or header["n"] < 1:
        raise _fail(path, f"n = {header['n']!r} is not a positive integer")
    if not isinstance(header["phi"], (int, float)) or not np.isfinite(header["phi"]):
        raise _fail(path, f"phi = {header['phi']!r} is not a finite number")
    return header


def read_state(path, group: str = "state") -> tuple[dict, State]:
    """(header, State) of the group ``state`` or ``samples/<k>``."""
    with _reading(path) as h5:
        header = _header(path, h5)
        if group not in h5:
            raise _fail(path, f"no group /{group}")
        return header, _read_group(path, h5[group], header)


def read_samples(path) -> tuple[dict, list[State]]:
    """(header, [State, ...]) of all /samples/<k>, in order."""
    with _reading(path) as h5:
        header = _header(path, h5)
        if "samples" not in h5:
            return header, []
        grp = h5["samples"]
        if not isinstance(grp, h5py.Group):
            raise _fail(path, "/samples is not a group")
        if not all(k.isdigit() for k in grp.keys()):
            raise _fail(path, f"/samples holds non-numeric keys {sorted(k for k in grp.keys() if not k.isdigit())}")
        keys = sorted(grp.keys(), key=int)
        return header, [_read_group(path, grp[k], header) for k in keys]


def read_table(path, name: str) -> np.ndarray | None:
    """Dataset /tables/<name>, or None when absent."""
    with _reading(path) as h5:
        _header(path, h5)
        key = f"tables/{name}"
        return h5[key][()] if key in h5 else None
