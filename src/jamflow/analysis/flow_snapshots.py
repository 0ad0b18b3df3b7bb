"""The per-snapshot record of a flow file: pressure, stress ratio, coordination
and the lowest mode of N = T^t T of every /samples/<k>, like a pruning row."""
from __future__ import annotations

import numpy as np
import pandas as pd

from jamflow.analysis.prune import SINGULAR_TOL, analyze_operator
from jamflow.core.errors import StateFileError
from jamflow.core.network import build_network, coordination, stress
from jamflow.core.state_file import read_header, read_samples

COORDINATION_RULES = {"d_plus_1": None, "two": 2, "one": 1, "all": 0}
"""Definitions of a flowing network's coordination: particles with fewer than this many
force-bearing contacts are rattlers, removed iteratively (None: D + 1, the rule of jammed and
constructed configurations; 0: every particle counts); columns z_<name>, delta_z_<name>,
N_prime_<name>."""

FLOW_RULE = "one"
"""The definition of z, delta_z and N_prime in flow: a particle is a rattler only when it has no
force-bearing contact. In flow the drag balances the contact forces, so a particle with one or
two contacts is part of the flowing network and its constrained motion counts; D + 1 is the
force balance of a static packing without drag. Flow networks are hypostatic, and the D + 1 rule
empties most of them (N' = 0, delta z undefined: 100 % of the 3D N = 128 and 256 snapshots at phi
0.56 and 0.59 of the large scene at 547fa73, 2026-12-21): a selection of the flow fits by
pressure. Table 1 reports every definition of COORDINATION_RULES beside this one."""


def flow_analysis(path, spectra_every: int = 0, force_tol: float = 1e-12,
                  singular_tol: float = SINGULAR_TOL) -> tuple[pd.DataFrame, dict]:
    """One record per /samples/<k> of a flow file, like a pruning row.

    The operator is built on all force-bearing contacts (f > force_tol max f);
    rattlers (FLOW_RULE) are excluded from z, z_c, delta z only (removing them from N would
    change f = -N^-1 gamma). Columns:
    phi, phi_requested (the header's: reached and asked for), sample, strain, p (from the LCP
    forces), mu, sigma, z, z_c, delta_z, N_prime (FLOW_RULE),
    z_<name>, delta_z_<name>, N_prime_<name> for each of COORDINATION_RULES, then
    the ``analyze_operator`` record with p_N = -<r|N^-1|gamma>/(D Omega) (must equal p when
    the LCP active set is exactly the force-bearing set), sample attrs p, z, mu as attr_p,
    attr_z, attr_mu. Spectra (dense) every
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
        s = stress(build_network(st.positions, st.pairs, st.box), f)
        row = {"sample": k, "strain": st.box.strain, "p": s.p, "mu": s.mu, "sigma": s.sigma}
        for name, least in COORDINATION_RULES.items():
            coord = coordination(pairs, st.n, st.dim, min_contacts=least)
            if name == FLOW_RULE:
                row.update({"z": coord.z, "z_c": coord.z_c, "delta_z": coord.delta_z, "N_prime": coord.n_nonrattlers})
            row.update({f"z_{name}": coord.z, f"delta_z_{name}": coord.delta_z, f"N_prime_{name}": coord.n_nonrattlers})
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
    table.insert(0, "phi", header.get("phi"))  # the state file header's: the phi the run has
    table.insert(1, "phi_requested", header.get("phi_requested", np.nan))  # the one it was asked for
    return table, spectra
