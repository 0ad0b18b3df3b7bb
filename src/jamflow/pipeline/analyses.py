"""The analyses behind ``jamflow prune`` and ``jamflow flow-analysis``, as functions with
explicit parameters, called by the command line and the workflow steps alike. Each checks
its outputs before any work, writes them together or not at all (atomic_write_all), with
the provenance of its input file, and returns the line it reports; each runs with one BLAS
thread (jamflow.engine.blas_threads), so that its spectra do not depend on the machine's cores."""
from __future__ import annotations

import json

from jamflow.core import bounds
from jamflow.engine.blas_threads import pinned_blas


@pinned_blas()
def prune(file: str, out: str, spectra_out: str | None = None, m_grid: list[int] | None = None,
          spectra_m: list[int] | None = None, m_dense: int = bounds.M_DENSE.default, n_log: int = bounds.N_LOG.default,
          delta_z_max: float = bounds.DELTA_Z_MAX.default, singular_tol: float = bounds.SINGULAR_TOL.default,
          warm_start: bool = True, spectra_delta_z: list[float] | None = None) -> str:
    """Constructed configurations of a jammed state file: the m weakest contacts removed for
    each m of ``m_grid`` (default: every m up to m_dense, then n_log log-spaced values up to
    delta z = delta_z_max), one CSV row per m at ``out``; full spectra of N for ``spectra_m``
    at ``spectra_out``. With ``spectra_delta_z``, both the grid and ``spectra_m`` are the m
    nearest to those delta z (analysis.prune.m_for_delta_z). The settings' bounds and defaults are
    jamflow.core.bounds' (ValueError, one line, outside them)."""
    from jamflow.analysis.prune import default_m_grid, jammed_network, m_for_delta_z, prune_file
    from jamflow.core.atomic import check_outputs
    from jamflow.core.provenance import provenance
    from jamflow.core.state_file import read_state
    from jamflow.core.table_files import write_outputs

    check_outputs([out, spectra_out], [file])
    for setting, value in ((bounds.M_DENSE, m_dense), (bounds.N_LOG, n_log), (bounds.DELTA_Z_MAX, delta_z_max),
                           (bounds.SINGULAR_TOL, singular_tol)):
        setting.check(value)
    _, state = read_state(file)
    jn = jammed_network(state)
    if spectra_delta_z:
        m_grid = spectra_m = m_for_delta_z(jn.f0.size, jn.n_prime, spectra_delta_z)
    for name, values in (("m", m_grid or []), ("spectra_m", spectra_m or [])):
        bad = [m for m in values if not 0 <= m < jn.f0.size]
        if bad:
            raise ValueError(f"prune: {name} = {bad[0]} is outside 0..{jn.f0.size - 1} (the state has "
                             f"{jn.f0.size} non-rattler contacts)")
    grid = list(m_grid or []) or default_m_grid(jn.f0.size, jn.n_prime, m_dense, n_log, delta_z_max)
    params = {"m_grid": [int(m) for m in grid], "spectra_m": list(spectra_m or []), "singular_tol": singular_tol,
              "warm_start": warm_start}
    table, spectra, attrs = prune_file(file, grid, params["spectra_m"], singular_tol=singular_tol,
                                       warm_start=warm_start)
    meta = provenance(inputs=file, params=params, commit=False)
    meta["state_attrs"] = json.dumps({k: attrs[k] for k in ("jammed", "jam_strain", "long_enough") if k in attrs})
    write_outputs(out, spectra_out, table, spectra, meta, "m")
    return f"{out}: {len(table)} configurations, {int(table.singular.sum())} singular"


@pinned_blas()
def flow_analysis(file: str, out: str, spectra_out: str | None = None, spectra_every: int = 0,
                  force_tol: float = 1e-12) -> str:
    """Per-snapshot p, z, delta z, omega_min of a flow file, one CSV row per sample at
    ``out``; full spectra every ``spectra_every`` samples at ``spectra_out``."""
    from jamflow.analysis.flow_snapshots import flow_analysis as analyse
    from jamflow.core.atomic import check_outputs
    from jamflow.core.provenance import provenance
    from jamflow.core.table_files import write_outputs

    check_outputs([out, spectra_out], [file])
    if spectra_every < 0 or not 0 <= force_tol < 1:
        raise ValueError(f"flow-analysis: need spectra_every >= 0 and force_tol in [0, 1), got {spectra_every} "
                         f"and {force_tol!r}")
    params = {"spectra_every": spectra_every, "force_tol": force_tol}
    table, spectra = analyse(file, spectra_every, force_tol)
    write_outputs(out, spectra_out, table, spectra, provenance(inputs=file, params=params, commit=False), "sample")
    return f"{out}: {len(table)} samples"
