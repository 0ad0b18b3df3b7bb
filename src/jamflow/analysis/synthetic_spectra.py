"""Synthetic data with known answers for the estimators of ``fits`` and ``spectra``
(tests and benchmarks). Nothing here is physics output: the laws and their
exponents are put in by hand.

- ``noisy_power_law``: y = A x^a with scatter in both log x and log y and a
  per-group offset of log y (points of one state or run correlated), as omega_min
  against p; the true exponent is ``slope``.
- ``crossover_power_law``: a pure power law below x_cross and another one above
  (continuous at x_cross), as a scaling that holds only at small delta z.
- ``constructed_pressures``: pressures of states pruned to a few delta z values,
  p = A_state dz^exponent, as the constructed spectra's configurations.
- ``plateau_spectra``: eigenvalue spectra of N whose density of states is a
  plateau above omega* = scale p^-delta (onset at half the plateau level: exactly
  omega*), falling as (omega / omega*)^sharpness below it, plus one isolated mode
  at omega_min ~ p^-1/2; the plateau level moves with p (the modes are normalised
  between 0 and omega_top, and omega* moves). ``plateau_onset_truth`` gives the
  onset at any threshold fraction.

Frequencies are dimensionless (units of ``jamflow.analysis.spectra``); spectra are
eigenvalues omega^2.
"""
from __future__ import annotations

import numpy as np


def noisy_power_law(rng: np.random.Generator, n_groups: int, per_group: int, slope: float = -0.5,
                    decades: float = 1.5, x0: float = 1.0, prefactor: float = 1.0, sd_x: float = 0.15,
                    sd_y: float = 0.15, sd_group: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, groups), each (n_groups * per_group,).

    The latent log x of every point is uniform over ``decades`` decades above x0;
    y = prefactor x_latent^slope e^(group offset, sd sd_group) e^(noise, sd sd_y),
    x = x_latent e^(noise, sd sd_x). groups: the group index of each point.
    """
    size = n_groups * per_group
    latent = np.log(x0) + rng.uniform(0.0, decades * np.log(10.0), size)
    groups = np.repeat(np.arange(n_groups), per_group)
    offset = sd_group * rng.normal(size=n_groups)[groups]
    ly = np.log(prefactor) + slope * latent + offset + sd_y * rng.normal(size=size)
    lx = latent + sd_x * rng.normal(size=size)
    return np.exp(lx), np.exp(ly), groups


def crossover_power_law(rng: np.random.Generator, n_groups: int, per_group: int, x_range=(0.03, 2.0),
                        x_cross: float = 0.5, slope_below: float = -2.85, slope_above: float = -1.5,
                        sd: float = 0.1, sd_group: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, groups), each (n_groups * per_group,): per group, x log-spaced over
    ``x_range`` (jittered by a common factor in [0.9, 1.1]) and
    y = x^slope_below for x <= x_cross, x_cross^slope_below (x / x_cross)^slope_above
    above, times e^(group offset, sd sd_group) e^(noise, sd sd)."""
    base = np.geomspace(*x_range, per_group)
    x = np.concatenate([base * rng.uniform(0.9, 1.1) for _ in range(n_groups)])
    groups = np.repeat(np.arange(n_groups), per_group)
    lx, lc = np.log(x), np.log(x_cross)
    ly = np.where(x <= x_cross, slope_below * lx, slope_below * lc + slope_above * (lx - lc))
    ly += sd_group * rng.normal(size=n_groups)[groups] + sd * rng.normal(size=x.size)
    return x, np.exp(ly), groups


def constructed_pressures(rng: np.random.Generator, n_states: int = 110,
                          delta_z=(0.05, 0.1, 0.2, 0.4, 0.8), exponent: float = -2.85,
                          sd_state: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """(p, groups), each (n_states * len(delta_z),): p = A_state dz^exponent with
    log A_state normal (sd sd_state) per state, one configuration per (state, dz)."""
    dz = np.tile(np.asarray(delta_z, dtype=np.float64), n_states)
    groups = np.repeat(np.arange(n_states), len(delta_z))
    amp = np.exp(sd_state * rng.normal(size=n_states))[groups]
    return amp * dz**exponent, groups


def _plateau_density(omega, omega_star, sharpness):
    u = (omega / omega_star) ** sharpness
    return u / (1.0 + u)


def plateau_spectra(rng: np.random.Generator, p, delta: float = 0.35, scale: float = 1.0,
                    omega_top: float = 2.5, n_modes: int = 200, sharpness: float = 4.0,
                    omega_min_scale: float = 0.3, sd_omega_min: float = 0.1) -> list[np.ndarray]:
    """One spectrum (n_modes eigenvalues omega^2, unsorted) per pressure in ``p``.

    n_modes - 1 frequencies are drawn (rejection sampling) from the density
    proportional to s(omega / omega*) on [0, omega_top], s(u) = u^k / (1 + u^k),
    k = sharpness, omega* = scale p^-delta (must lie well below omega_top); one
    isolated mode sits at omega_min = omega_min_scale p^-1/2 e^(noise, sd sd_omega_min).
    """
    spectra = []
    for pk in np.asarray(p, dtype=np.float64):
        omega_star = scale * pk**-delta
        modes = np.empty(0)
        while modes.size < n_modes - 1:
            trial = rng.uniform(0.0, omega_top, 2 * n_modes)
            keep = rng.uniform(size=trial.size) < _plateau_density(trial, omega_star, sharpness)
            modes = np.concatenate([modes, trial[keep]])
        low = omega_min_scale * pk**-0.5 * np.exp(sd_omega_min * rng.normal())
        spectra.append(np.r_[low, modes[: n_modes - 1]] ** 2)
    return spectra


def plateau_onset_truth(p, frac: float = 0.5, delta: float = 0.35, scale: float = 1.0,
                        sharpness: float = 4.0):
    """omega where the density of ``plateau_spectra`` is ``frac`` x its plateau value:
    scale p^-delta (frac / (1 - frac))^(1 / sharpness)."""
    return scale * np.asarray(p, dtype=np.float64) ** -delta * (frac / (1.0 - frac)) ** (1.0 / sharpness)
