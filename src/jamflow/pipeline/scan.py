"""Where a system shear-jams: a few packing fractions at one (D, N), a handful of seeds each,
sheared from the isotropic start to max_strain; per phi, the fractions that jammed before
min_strain ('jammed_early'), after it ('jammed'), not at all ('unjammed') or failed, with the jamming
strains (``jamflow scan``; the table is jamflow.analysis.jamming_strains.outcome_fractions). The
tool for choosing a scene's phi: the paper's criterion is a jam after strain >= 2. Runs are
independent and spread over ``jobs`` processes, which are stopped with the scan (a signal or
an error in it terminates them at once)."""
from __future__ import annotations

import multiprocessing
import signal
import time

import pandas as pd

from jamflow.engine.blas_threads import pinned_blas
from jamflow.engine.settings import EngineConfig


def _worker_signals() -> None:
    """A worker's signals: SIGTERM (the scan's terminate) ends it at once, SIGINT (Ctrl-C
    reaches the whole process group) is left to the scan, which terminates the workers. The
    handler inherited from the command line would raise SystemExit inside a worker, where
    the pool's own locks can leave it hanging."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pinned_blas()
def _one_run(task: tuple) -> dict:
    """The outcome of one shear-to-jam run (no state file). A run that fails in the engine, in
    the sparse factor or in its geometry, or cannot build its start, is the outcome 'failed',
    with the error's line (the scan goes on). ``task``: (dim, n, phi, seed, min_strain,
    max_strain, engine)."""
    from jamflow.core.errors import CholmodError, EngineError, GeometryError, LCPError, PackingError
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.protocols import Progress, shear_to_jam
    from jamflow.engine.stepped import simulation

    dim, n, phi, seed, min_strain, max_strain, engine = task
    cpu = time.process_time()
    row = {"dim": dim, "n": n, "phi": phi, "phi_actual": float("nan"), "seed": seed, "outcome": "failed",
           "jam_strain": float("nan"), "events": 0, "cpu_s": 0.0, "error": ""}
    sim = None
    try:
        x, radii, box, row["phi_actual"] = isotropic_packing(dim, n, phi, seed)
        sim = simulation(x, radii, box, engine)
        _, attrs, _ = shear_to_jam(sim, min_strain, max_strain, Progress("scan", enabled=False))
        row.update(outcome=attrs["outcome"], jam_strain=attrs["jam_strain"], events=attrs["events"])
    except (EngineError, LCPError, PackingError, CholmodError, GeometryError) as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["events"] = sim.events if sim is not None else 0
    row["cpu_s"] = time.process_time() - cpu
    return row


def jamming_scan(dim: int, n: int, phis, seeds, min_strain: float, max_strain: float,
                 engine: EngineConfig = EngineConfig(), jobs: int = 1, log=print) -> pd.DataFrame:
    """One row per (phi, seed): dim, n, phi, phi_actual, seed, outcome, jam_strain (NaN unless
    jammed), events, cpu_s, error (why a 'failed' run failed). ``log`` gets a line per
    finished run."""
    from jamflow.engine.packing import validate_request
    from jamflow.engine.protocols import check_jam_request

    for phi in phis:
        validate_request(dim, n, phi)
    check_jam_request(min_strain, max_strain)
    tasks = [(dim, n, float(phi), int(seed), min_strain, max_strain, engine) for phi in phis for seed in seeds]
    rows = []
    # multiprocessing.Pool, not ProcessPoolExecutor: leaving the block (a SIGTERM's SystemExit
    # included) terminates the workers instead of waiting for their runs to end
    with multiprocessing.Pool(max(1, jobs), initializer=_worker_signals) as pool:
        for row in pool.imap(_one_run, tasks):
            log(f"phi {row['phi']:g} seed {row['seed']}: {row['outcome']}"
                + (f" at strain {row['jam_strain']:.4f}" if row["outcome"].startswith("jammed") else "")
                + (f" ({row['error']})" if row["error"] else "")
                + f" ({row['events']} events, {row['cpu_s']:.1f} CPU s)")
            rows.append(row)
    return pd.DataFrame(rows)
