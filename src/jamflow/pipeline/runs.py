"""The runs behind ``jamflow shear-jam`` and ``jamflow flow``, as functions with explicit
parameters: the command line (jamflow.cli) and the workflow steps
(jamflow.pipeline.commands) both call them (the analyses: jamflow.pipeline.analyses). Each
checks its outputs before any work (jamflow.core.atomic.check_outputs), runs with one BLAS
thread (jamflow.engine.blas_threads), writes them atomically and returns the line it reports.
Units: lengths in d (the small diameter), strains and times in units of gammadot = 1.
Expected failures raise the errors of jamflow.core.errors."""
from __future__ import annotations

from jamflow.engine.blas_threads import pinned_blas
from jamflow.engine.settings import CHECKPOINT_EVERY, EngineConfig, user_settings

UNITS = "d=1 (small diameter), xi0=1, gammadot=1; p = p_p d^(D-2)/(gammadot xi0)"


def _start(out: str, kind: str, args: dict, engine: EngineConfig, checkpoint_every: float):
    """(Simulation, phi reached, Checkpoints, resumed progress or None), after checking
    ``out``: the run continues from ``out``'s checkpoint when there is one (written by the
    same kind, args and engine), else starts from the isotropic packing of args."""
    from jamflow.core.atomic import check_outputs
    from jamflow.engine.checkpoint import Checkpoints, checkpoint_path, run_identity
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.protocols import PROGRESS
    from jamflow.engine.stepped import simulation

    check_outputs([out, checkpoint_path(out)])  # before the run, not after it
    checkpoints = Checkpoints(checkpoint_path(out), run_identity(kind, args, engine), checkpoint_every,
                              progress=PROGRESS[kind] + ("phi",))
    resumed = checkpoints.resume(engine)
    if resumed is not None:
        sim, progress = resumed
        phi_actual = progress["phi"]
    else:
        x, radii, box, phi_actual = isotropic_packing(args["dim"], args["n"], args["phi"], args["seed"])
        sim, progress = simulation(x, radii, box, engine), None
    checkpoints.extra["phi"] = phi_actual
    return sim, phi_actual, checkpoints, progress


def _run(protocol, checkpoints, resumed, *args):
    """protocol(*args, checkpoints=, resumed=); a run that fails in the engine
    (deterministically: its rerun would fail the same way) leaves no checkpoint behind."""
    from jamflow.core.errors import EngineError, LCPError

    try:
        return protocol(*args, checkpoints=checkpoints, resumed=resumed)
    except (EngineError, LCPError):
        checkpoints.remove()
        raise


def _run_header(phi_requested: float, phi: float, seed: int, engine: EngineConfig) -> dict:
    header = {"phi": phi, "phi_requested": phi_requested, "seed": seed, "units": UNITS}
    header.update({f"engine_{f.name}": getattr(engine, f.name) for f in user_settings()})
    return header


@pinned_blas()
def shear_jam(out: str, dim: int, n: int, phi: float, seed: int, min_strain: float, max_strain: float,
              engine: EngineConfig = EngineConfig(), checkpoint_every: float = CHECKPOINT_EVERY) -> str:
    """Shear an isotropic packing until it shear-jams or reaches ``max_strain``; the state
    file at ``out`` holds the final state and the time series. A checkpoint ``out``.ckpt is
    written every ``checkpoint_every`` CPU seconds (jamflow.engine.checkpoint) and continued
    by the same call; it is removed once ``out`` is written."""
    from jamflow.core.state_file import write_states
    from jamflow.engine.protocols import TIMESERIES_COLUMNS, Progress, check_jam_request
    from jamflow.engine.protocols import shear_to_jam as run_protocol

    check_jam_request(min_strain, max_strain)
    args = {"dim": dim, "n": n, "phi": phi, "seed": seed, "min_strain": min_strain, "max_strain": max_strain}
    sim, phi_actual, checkpoints, resumed = _start(out, "shear-jam", args, engine, checkpoint_every)
    state, attrs, series = _run(run_protocol, checkpoints, resumed, sim, min_strain, max_strain,
                                Progress(f"shear-jam seed {seed}"))
    header = _run_header(phi, phi_actual, seed, engine) | {
        "min_strain": min_strain, "max_strain": max_strain, "timeseries_columns": ",".join(TIMESERIES_COLUMNS)}
    write_states(out, header, state=state, tables={"timeseries": series})
    checkpoints.remove()
    where = f"at strain {attrs['jam_strain']:.4f}" if attrs["jammed"] else f"by strain {max_strain:g}"
    return f"{out}: {attrs['outcome']} {where}, {attrs['events']} events, {attrs['wall_seconds']:.1f} s"


@pinned_blas()
def flow(out: str, dim: int, n: int, phi: float, seed: int, strain: float, transient: float, sample_every: float,
         engine: EngineConfig = EngineConfig(), checkpoint_every: float = CHECKPOINT_EVERY) -> str:
    """Steady shear flow: ``transient`` strain discarded, then snapshots every
    ``sample_every`` over ``strain``, in the state file at ``out``; checkpoints as in
    shear_jam. NoFlowSample (with whether and where it jammed) when no snapshot was reached."""
    from jamflow.core.errors import NoFlowSample
    from jamflow.core.state_file import write_states
    from jamflow.engine.protocols import TIMESERIES_COLUMNS, Progress, check_flow_request, sample_flow

    check_flow_request(strain, transient, sample_every)  # before the packing is built
    args = {"dim": dim, "n": n, "phi": phi, "seed": seed, "strain": strain, "transient": transient,
            "sample_every": sample_every}
    sim, phi_actual, checkpoints, resumed = _start(out, "flow", args, engine, checkpoint_every)
    samples, attrs, series = _run(sample_flow, checkpoints, resumed, sim, strain, transient, sample_every,
                                  Progress(f"flow seed {seed}"))
    if not samples:
        checkpoints.remove()
        raise NoFlowSample(f"flow run produced no sample (jammed={attrs['jammed']}); lower phi or the transient",
                           {"jammed": bool(attrs["jammed"]), "jam_strain": attrs["jam_strain"], "n_samples": 0})
    header = _run_header(phi, phi_actual, seed, engine) | dict(attrs) | {
        "strain": strain, "timeseries_columns": ",".join(TIMESERIES_COLUMNS)}
    write_states(out, header, samples=samples, tables={"timeseries": series})
    checkpoints.remove()
    return (f"{out}: {len(samples)} samples, jammed={attrs['jammed']}, {attrs['events']} events, "
            f"{attrs['wall_seconds']:.1f} s")
