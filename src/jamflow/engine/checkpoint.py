"""Checkpoints of a run: the engine state and the protocol's progress, written atomically
beside the run's output (``OUT.ckpt``), so that a run stopped by a job's time limit (SIGTERM,
SIGKILL) continues from its last checkpoint when the same command is run again.

Checkpoints are taken only at resync points (``Simulation.at_resync``), where the solver has
just forgotten its history: the resumed run is then the uninterrupted run bit for bit. A
checkpoint records what made it (the command, its arguments, the engine settings and a digest
of the engine's sources) and is refused in one line (CheckpointError) when any of these
differ. The file is an uncompressed ``.npz`` (no pickles) with one JSON entry for the rest.
"""
from __future__ import annotations

import io
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from jamflow import source_digest
from jamflow.core.errors import CheckpointError
from jamflow.core.geometry import Box
from jamflow.core.state_file import State, atomic_write
from jamflow.engine.settings import CHECKPOINT_EVERY, EngineConfig
from jamflow.engine.simulation import Simulation

FORMAT = "jamflow-checkpoint-1"
ENGINE_PACKAGES = ("core", "linalg", "engine")
"""The subpackages whose sources make a trajectory: an edit of any refuses older checkpoints."""


def checkpoint_path(out) -> Path:
    """The checkpoint of the run whose output is ``out``."""
    return Path(str(out) + ".ckpt")


def run_identity(kind: str, args: dict, engine: EngineConfig) -> dict:
    """What a checkpoint must match to be continued: the command, its arguments (JSON
    values), every engine setting and the digest of the engine's sources."""
    return {"format": FORMAT, "kind": kind, "args": args, "engine": asdict(engine),
            "source": source_digest(ENGINE_PACKAGES)}


class Checkpoints:
    """The checkpoints of one run at ``path``: ``save`` at the first resync point after every
    ``every`` CPU seconds (0: at every resync point), ``resume`` to continue, ``remove`` once
    the run's output is written. ``identity``: see run_identity; ``extra``: entries saved
    with every checkpoint's progress (the caller's, e.g. the packing fraction reached)."""

    def __init__(self, path, identity: dict, every: float = CHECKPOINT_EVERY):
        if not every >= 0:
            raise ValueError(f"checkpoint interval must be >= 0 CPU seconds, got {every!r}")
        self.path = Path(path)
        self.identity = json.loads(json.dumps(identity))  # as it reads back
        self.every = every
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
        CheckpointError (one line) for a file that is not a checkpoint of this run."""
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
            engine = {name: _get(arrays, f"engine/{name}", kind) for name, kind in meta["engine"].items()}
            progress = {name: _get(arrays, f"progress/{name}", kind) for name, kind in meta["progress"].items()}
            for name, states in meta["samples"].items():
                progress[name] = [_get_state(arrays, f"{name}/{k}", attrs) for k, attrs in enumerate(states)]
            return Simulation.restore(engine, config), progress
        except (KeyError, ValueError, TypeError) as exc:
            raise CheckpointError(f"checkpoint {self.path} is damaged ({exc}); "
                                  "delete it to start the run over") from None

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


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
