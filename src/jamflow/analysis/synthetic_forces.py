"""Synthetic contact forces with a known answer, at the sample sizes the scenes produce, for the
estimators of theta, kappa and chi (tests and ``jamflow bench estimators``). Nothing here is
physics output: these are draws from distributions chosen so that the estimated exponent is
known exactly.

- ``jammed_forces``: per jammed state, n_contacts forces f/<f> whose density near 0 is
  ~ x^theta: 'power' (x^theta on (0, x_c], then an exponential bulk: the power law holds
  exactly below x_c) or 'gamma' (Gamma(1 + theta), which bends early: the local slope at x is
  theta - (1 + theta) x).
- ``eroded_flow``: flow snapshots grouped in runs, each with a pressure p and delta z, whose
  P(f/p) has a low tail A (f/f*)^chi below f* = c p delta z^kappa, the same A in every snapshot,
  and a bulk that does not move with delta z: the curves of Fig. 4b collapse exactly at kappa.

Defaults are the default scene's sizes: 110 jammed 3D N = 64 states of ~190 contacts; 12 flow
runs of 24 snapshots of ~290 contacts, delta z 0.5-1.3.
"""
from __future__ import annotations

import numpy as np

PLATEAU_END = 3.0
"""Where the flat part of the synthetic densities ends and their exponential bulk begins."""


def _power_with_bulk(rng, theta: float, size: int, x_c: float, level: float) -> np.ndarray:
    """Draws from P(x) = level (x/x_c)^theta on (0, x_c], level on (x_c, PLATEAU_END], level
    exp(-lam (x - PLATEAU_END)) above, lam normalising it. ValueError when x_c > PLATEAU_END or
    the tail and plateau already hold all the mass."""
    m_tail, m_flat = level * x_c / (1 + theta), level * (PLATEAU_END - x_c)
    m_exp = 1.0 - m_tail - m_flat
    if m_exp <= 0 or x_c > PLATEAU_END:
        raise ValueError("synthetic forces: the tail and plateau hold all the mass; lower level or x_c")
    lam = level / m_exp
    seg = rng.choice(3, size=size, p=[m_tail, m_flat, m_exp])
    u = rng.uniform(size=size)
    return np.select([seg == 0, seg == 1], [x_c * u ** (1 / (1 + theta)), x_c + (PLATEAU_END - x_c) * u],
                     PLATEAU_END + rng.exponential(1 / lam, size=size))


def jammed_forces(rng, theta: float, n_states: int = 110, n_contacts: int = 190, shape: str = "power",
                  x_c: float = 0.3, level: float = 0.25) -> list[np.ndarray]:
    """n_states arrays of n_contacts positive forces, each divided by its own mean (x = f/<f>);
    small-x density ~ x^theta ('power': exactly below x_c relative to the undivided draw;
    'gamma': Gamma(1 + theta))."""
    out = []
    for _ in range(n_states):
        if shape == "power":
            x = _power_with_bulk(rng, theta, n_contacts, x_c, level)
        elif shape == "gamma":
            x = rng.gamma(1 + theta, size=n_contacts)
        else:
            raise ValueError(f"jammed_forces: unknown shape {shape!r} (power, gamma)")
        out.append(x / x.mean())
    return out


def eroded_flow(rng, kappa: float = 1.0, chi: float = 0.38, n_runs: int = 12, samples_per_run: int = 24,
                n_contacts: int = 290, delta_z_runs=(0.5, 1.3), delta_z_sd: float = 0.15, c: float = 1.0,
                p_of_dz: tuple[float, float] = (3.0, -2.7), p_sd: float = 0.2, level: float = 0.25) -> dict:
    """Flow snapshots with P(f/p) = level (f/f*)^chi below f* = c p delta z^kappa.

    Runs have a mean delta z spread geometrically over ``delta_z_runs``; each snapshot draws
    delta z lognormally about it (sd ``delta_z_sd`` in log) and p = a delta z^b e^(N(0, p_sd))
    with (a, b) = p_of_dz. Returns {forces: list of (n_contacts,) arrays, p, delta_z, run:
    (n_samples,) arrays, truth: {kappa, chi}}. ValueError when c delta z^kappa exceeds
    PLATEAU_END (the tail would reach into the bulk)."""
    run_dz = np.geomspace(*delta_z_runs, n_runs)
    forces, p, dz, run = [], [], [], []
    for r, mean_dz in enumerate(run_dz):
        for _ in range(samples_per_run):
            d = mean_dz * np.exp(rng.normal(0, delta_z_sd))
            x_star = c * d**kappa
            pk = p_of_dz[0] * d ** p_of_dz[1] * np.exp(rng.normal(0, p_sd))
            forces.append(pk * _power_with_bulk(rng, chi, n_contacts, x_star, level))
            p.append(pk)
            dz.append(d)
            run.append(r)
    return {"forces": forces, "p": np.array(p), "delta_z": np.array(dz), "run": np.array(run),
            "truth": {"kappa": kappa, "chi": chi}}
