"""Checkpoints of a run: the engine state and the protocol's progress, written atomically
beside the run's output (``OUT.ckpt``), so that a run stopped by a job's time limit (SIGTERM,
SIGKILL) continues from its last checkpoint when the same command is run again.

Checkpoints are taken only at resync points (``Simulation.at_resync``), where the solver has
just forgotten its history: the resumed run is then the uninterrupted run bit for bit. A
checkpoint records what made it (the command, its arguments, the engine settings and a digest
of the engine's sources) and is refused in one line (CheckpointError) when any of these
differ. Its content is checked as a state file's is (Simulation.restore, check_engine_state;
the samples by state_file.check_configuration) and against a SHA-256 checksum of its arrays
and entries written with it: a damaged or altered checkpoint is refused in one line and left
in place. The file is an uncompressed ``.npz`` (no pickles) with one JSON entry for the rest.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from jamflow.core.atomic import atomic_write
from jamflow.core.errors import CheckpointError
from jamflow.core.geometry import Box
from jamflow.core.sources import package_sources, source_digest
from jamflow.core.state_file import State, check_configuration
from jamflow.engine.settings import CHECKPOINT_EVERY, EngineConfig
from jamflow.engine.simulation import Simulation
from jamflow.engine.stepped import restored

FORMAT = "jamflow-checkpoint-2"
ENGINE_PACKAGES = ("core", "linalg", "engine")
"""The subpackages whose sources make a trajectory: an edit of any refuses older checkpoints."""


def checkpoint_path(out) -> Path:
    """The checkpoint of the run whose output is ``out``."""
    return Path(str(out) + ".ckpt")


def run_identity(kind: str, args: dict, engine: EngineConfig) -> dict:
    """What a checkpoint must match to be continued: the command, its arguments (JSON
    values), every engine setting and the digest of the engine's sources."""
    return {"format": FORMAT, "kind": kind, "args": args, "engine": asdict(engine),
            "source": source_digest(package_sources(ENGINE_PACKAGES))}


class Checkpoints:
    """The checkpoints of one run at ``path``: ``save`` at the first resync point after every
    ``every`` CPU seconds (0: at every resync point), ``resume`` to continue, ``remove`` once
    the run's output is written. ``identity``: see run_identity (its args hold the run's dim
    and n); ``extra``: entries saved with every checkpoint's progress (the caller's, e.g. the
    packing fraction reached, ``phi``, against which the configurations are checked);
    ``progress``: the names a checkpoint's progress must hold, extra's included."""

    def __init__(self, path, identity: dict, every: float = CHECKPOINT_EVERY, progress: tuple = ()):
        if not every >= 0:
            raise ValueError(f"checkpoint interval must be >= 0 CPU seconds, got {every!r}")
        self.path = Path(path)
        self.identity = json.loads(json.dumps(identity))  # as it reads back
        self.every = every
        self.progress = tuple(progress)
        self.extra = {}
        self._last = time.process_time()

    def due(self, sim: Simulation) -> bool:
        """Whether a checkpoint is to be written now (a resync point, the interval elapsed)."""
        return sim.at_resync and time.process_time() - self._last >= self.every

    def save(self, sim: Simulation, progress: dict) -> None:
        """Write the checkpoint atomically: sim's engine state and the protocol's ``progress``
        (name -> array, float, int, str or list of States)."""
        arrays, meta = {}, {"identity": self.identity, "engine": {}, "progress": {}, "samples": {}}
        for name, value in sim.engine_state().items():
            _put(arrays, meta["engine"], f"engine/{name}", name, value)
        for name, value in (progress | self.extra).items():
            if isinstance(value, list):
                meta["samples"][name] = [_put_state(arrays, f"{name}/{k}", s) for k, s in enumerate(value)]
            else:
                _put(arrays, meta["progress"], f"progress/{name}", name, value)
        meta["checksum"] = _checksum(arrays, meta)
        arrays["meta"] = np.array(json.dumps(meta))

        def write(tmp):
            image = io.BytesIO()
            np.savez(image, **arrays)
            with open(tmp, "wb") as fh:
                fh.write(image.getbuffer())

        atomic_write(self.path, write)
        self._last = time.process_time()

    def resume(self, config: EngineConfig) -> tuple[Simulation, dict] | None:
        """(Simulation, progress) from the checkpoint, or None when there is none. Raises
        CheckpointError (one line) for a file that is not a checkpoint of this run or whose
        content is damaged (checksum, or the checks of _restore)."""
        if not self.path.exists():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files}
            meta = json.loads(str(arrays.pop("meta")))
            identity = meta["identity"]
        except Exception as exc:  # any unreadable file: the reason in one line
            raise CheckpointError(f"checkpoint {self.path} cannot be read ({type(exc).__name__}: {exc}); "
                                  "delete it to start the run over") from None
        if identity != self.identity:
            differ = _differences(identity, self.identity)
            raise CheckpointError(f"checkpoint {self.path} was written by another run (it differs in "
                                  f"{', '.join(differ)}); delete it to start the run over")
        try:
            if meta.get("checksum") != _checksum(arrays, meta):
                raise ValueError("its arrays and entries do not match the checksum written with them")
            return self._restore(arrays, meta, config)
        except (KeyError, ValueError, TypeError, AttributeError, ZeroDivisionError) as exc:
            why = f"missing entry {exc}" if isinstance(exc, KeyError) else str(exc)
            raise CheckpointError(f"checkpoint {self.path} is damaged ({why}); "
                                  "delete it to start the run over") from None

    def _restore(self, arrays: dict, meta: dict, config: EngineConfig) -> tuple[Simulation, dict]:
        """(Simulation, progress) of a checkpoint's content, checked: the engine state by
        Simulation.restore, the progress names (self.progress), its scalars finite numbers,
        its arrays finite float64 and its samples valid configurations of the run (ValueError)."""
        engine = {name: _get(arrays, f"engine/{name}", kind) for name, kind in meta["engine"].items()}
        progress = {name: _get(arrays, f"progress/{name}", kind) for name, kind in meta["progress"].items()}
        for name, states in meta["samples"].items():
            progress[name] = [_get_state(arrays, f"{name}/{k}", attrs) for k, attrs in enumerate(states)]
        if set(progress) != set(self.progress):
            raise ValueError(f"progress holds {sorted(progress)}, expected {sorted(self.progress)}")
        for name, value in progress.items():
            _check_progress(name, value)
        args = self.identity["args"]
        header = {"dim": args["dim"], "n": args["n"], "phi": progress.get("phi")}
        for name in meta["samples"]:
            for k, state in enumerate(progress[name]):
                parts = {"positions": state.positions, "radii": state.radii, "box": state.box.lengths,
                         "pairs": state.pairs, "forces": state.forces}
                check_configuration(ValueError, f"sample {name}/{k}", parts, state.box.strain, state.attrs,
                                    header | {"engine_overlap_tol": config.overlap_tol})
        return restored(engine, config, header), progress

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


def _checksum(arrays: dict, meta: dict) -> str:
    """SHA-256 of a checkpoint's arrays (name, dtype, shape, bytes; ``meta`` excluded) and of
    its JSON entries apart from the checksum itself."""
    digest = hashlib.sha256()
    for name in sorted(k for k in arrays if k != "meta"):
        value = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{value.dtype.str}|{value.shape}|".encode())
        digest.update(value.tobytes())
    digest.update(json.dumps({k: v for k, v in meta.items() if k != "checksum"}, sort_keys=True).encode())
    return digest.hexdigest()


def _check_progress(name: str, value) -> None:
    """ValueError unless a progress entry is a finite number, a finite float64 array or a list
    (of samples, checked as configurations by the caller)."""
    if isinstance(value, list):
        return
    if isinstance(value, np.ndarray):
        if value.dtype != np.float64 or not np.isfinite(value).all():
            raise ValueError(f"progress {name} is not a finite float64 array")
    elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"progress {name} = {value!r} is not a finite number")


def _put(arrays: dict, meta: dict, key: str, name: str, value) -> None:
    """Store one entry: arrays as themselves, scalars as their JSON value (exact for floats)."""
    if isinstance(value, np.ndarray):
        arrays[key] = value
        meta[name] = "array"
    else:
        meta[name] = {"value": value.item() if isinstance(value, np.generic) else value}


def _get(arrays: dict, key: str, kind):
    return arrays[key] if kind == "array" else kind["value"]


def _put_state(arrays: dict, key: str, state: State) -> dict:
    """Store a sample's arrays; its attrs and box strain go into the JSON part."""
    for name in ("positions", "radii", "pairs", "forces"):
        arrays[f"{key}/{name}"] = getattr(state, name)
    arrays[f"{key}/lengths"] = state.box.lengths
    return {"attrs": state.attrs, "strain": state.box.strain}


def _get_state(arrays: dict, key: str, stored: dict) -> State:
    box = Box(arrays[f"{key}/lengths"], stored["strain"])
    return State(arrays[f"{key}/positions"], arrays[f"{key}/radii"], box, arrays[f"{key}/pairs"],
                 arrays[f"{key}/forces"], stored["attrs"])


def _differences(found: dict, wanted: dict) -> list[str]:
    """Names of the entries (arguments and engine settings one level down) that differ."""
    out = []
    for key in sorted(set(found) | set(wanted)):
        a, b = found.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict) and key in ("args", "engine"):
            out += [f"{key} {k}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        elif a != b:
            out.append({"source": "the engine's sources"}.get(key, key))
    return out
