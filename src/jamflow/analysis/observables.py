"""Scalar observables of one saved configuration (used by `jamflow inspect` and
the flow sampler): coordination, stresses and overlaps."""
from __future__ import annotations

import numpy as np

from jamflow.core.geometry import gaps, max_overlap
from jamflow.core.network import build_network, coordination, net_forces, stress
from jamflow.core.state_file import State


def state_summary(state: State, phi: float | None = None) -> dict:
    """Dictionary of N, D, phi, strain, Nc, N', z, z_c, delta z, p, mu, sigma,
    the largest overlap [d], the largest contact gap [d] and the force-balance
    residual max_i |F_i| / mean f (units xi0 = gammadot = d = 1)."""
    net = build_network(state.positions, state.pairs, state.box)
    coord = coordination(state.pairs, state.n, state.dim)
    st = stress(net, state.forces) if net.n_contacts else None
    contact_gaps = gaps(state.positions, state.radii, state.pairs, state.box)
    mean_f = float(np.mean(np.abs(state.forces))) if net.n_contacts else 0.0
    balance = float(np.abs(net_forces(net, state.forces)).max() / mean_f) if mean_f > 0 else 0.0
    return {
        "N": state.n,
        "D": state.dim,
        "phi": phi,
        "strain": state.box.strain,
        "Nc": net.n_contacts,
        "N_prime": coord.n_nonrattlers,
        "Nc_nonrattler": coord.n_contacts,
        "z": coord.z,
        "z_c": coord.z_c,
        "delta_z": coord.delta_z,
        "p": st.p if st else 0.0,
        "mu": st.mu if st else float("nan"),
        "sigma": st.sigma if st else 0.0,
        "max_overlap": max_overlap(state.positions, state.radii, state.box),
        "max_contact_gap": float(contact_gaps.max()) if contact_gaps.size else 0.0,
        "net_force_over_mean_f": balance,
    }
