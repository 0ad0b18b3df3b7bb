"""The runs behind ``jamflow shear-jam`` and ``jamflow flow``, as functions with explicit
parameters: the command line (jamflow.cli) and the workflow steps
(jamflow.pipeline.commands) both call them (the analyses: jamflow.pipeline.analyses). Each
checks its outputs before any work
(jamflow.core.state_file.check_outputs), writes them atomically and returns the line
it reports. Units: lengths in d (the small diameter), strains and times in units of
gammadot = 1. Expected failures raise the errors of jamflow.core.errors."""
from __future__ import annotations

from jamflow.engine.settings import EngineConfig, user_settings

UNITS = "d=1 (small diameter), xi0=1, gammadot=1; p = p_p d^(D-2)/(gammadot xi0)"


def _start(out: str, dim: int, n: int, phi: float, seed: int, engine: EngineConfig):
    """(Simulation, phi reached) from the isotropic start, after checking ``out``."""
    from jamflow.core.state_file import check_outputs
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.simulation import Simulation

    check_outputs([out])  # before the run, not after it
    x, radii, box, phi_actual = isotropic_packing(dim, n, phi, seed)
    return Simulation(x, radii, box, engine), phi_actual


def _run_header(phi_requested: float, phi: float, seed: int, engine: EngineConfig) -> dict:
    header = {"phi": phi, "phi_requested": phi_requested, "seed": seed, "units": UNITS}
    header.update({f"engine_{f.name}": getattr(engine, f.name) for f in user_settings()})
    return header


def shear_jam(out: str, dim: int, n: int, phi: float, seed: int, min_strain: float, max_strain: float,
              engine: EngineConfig = EngineConfig()) -> str:
    """Shear an isotropic packing until it shear-jams or reaches ``max_strain``; the state
    file at ``out`` holds the final state and the time series."""
    from jamflow.core.state_file import write_states
    from jamflow.engine.protocols import TIMESERIES_COLUMNS, Progress, check_jam_request
    from jamflow.engine.protocols import shear_to_jam as run_protocol

    check_jam_request(min_strain, max_strain)
    sim, phi_actual = _start(out, dim, n, phi, seed, engine)
    state, attrs, series = run_protocol(sim, min_strain, max_strain, Progress(f"shear-jam seed {seed}"))
    header = _run_header(phi, phi_actual, seed, engine) | {
        "min_strain": min_strain, "max_strain": max_strain, "timeseries_columns": ",".join(TIMESERIES_COLUMNS)}
    write_states(out, header, state=state, tables={"timeseries": series})
    where = f"at strain {attrs['jam_strain']:.4f}" if attrs["jammed"] else f"by strain {max_strain:g}"
    return f"{out}: {attrs['outcome']} {where}, {attrs['events']} events, {attrs['wall_seconds']:.1f} s"


def flow(out: str, dim: int, n: int, phi: float, seed: int, strain: float, transient: float, sample_every: float,
         engine: EngineConfig = EngineConfig()) -> str:
    """Steady shear flow: ``transient`` strain discarded, then snapshots every
    ``sample_every`` over ``strain``, in the state file at ``out``."""
    from jamflow.core.state_file import write_states
    from jamflow.engine.protocols import TIMESERIES_COLUMNS, Progress, check_flow_request, sample_flow

    check_flow_request(strain, transient, sample_every)  # before the packing is built
    sim, phi_actual = _start(out, dim, n, phi, seed, engine)
    samples, attrs, series = sample_flow(sim, strain, transient, sample_every, Progress(f"flow seed {seed}"))
    if not samples:
        raise ValueError(f"flow run produced no sample (jammed={attrs['jammed']}); lower phi or the transient")
    header = _run_header(phi, phi_actual, seed, engine) | dict(attrs) | {
        "strain": strain, "timeseries_columns": ",".join(TIMESERIES_COLUMNS)}
    write_states(out, header, samples=samples, tables={"timeseries": series})
    return (f"{out}: {len(samples)} samples, jammed={attrs['jammed']}, {attrs['events']} events, "
            f"{attrs['wall_seconds']:.1f} s")
