"""Numerical settings of the engine: the dynamics (EngineConfig) and the contact-force
solve (LCPTolerances). A light module (no numba), so that the command line and the
workflow's scene schema can be built from the fields without importing the engine."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from jamflow.core.bounds import Bound, Setting

MIN_STEP = 1e-9
"""Smallest step cap accepted (max_strain_step [strain], max_displacement [d]): below it a
run of unit strain takes more than 1e9 steps."""
HOLD_TOL = 1e-6
"""Default hold band [d] (EngineConfig.hold_tol): an active contact stays closed while its gap is below
it, so a contact's gap_tol may not exceed it."""
ENGINES = ("exact", "stepped")
"""EngineConfig.engine: jamflow.engine.simulation.Simulation or jamflow.engine.stepped.SteppedSimulation."""
STRAIN_STEP = 5e-4
"""Default strain step of the stepped engine (EngineConfig.strain_step) [strain]: the one step of
the front (docs/benchmarks.md, 2026-12-24) whose 3D N = 256 flows keep p, mu, z and the low-force
tail within the 95 % interval of their difference from the exact engine's (1e-3 and 2e-3 do not)."""
CHECKPOINT_EVERY = 600.0
"""Default CPU seconds between a run's checkpoints (jamflow.engine.checkpoint): the first
resync point after each interval."""


def _user(help_text: str, unit: str, bound: Bound) -> dict:
    """Field metadata of a setting the user may change (a CLI flag, a scene key): its help text,
    unit and Bound (jamflow.core.bounds), which EngineConfig enforces."""
    return {"help": help_text, "unit": unit, "bound": bound}


@dataclass(frozen=True)
class LCPTolerances:
    """Relative tolerances of the contact-force solve.

    force: f_a >= -force * max(f) counts as non-negative.
    rate: w_a >= -rate * max|g| counts as non-negative.
    pivot: an LU pivot below pivot * max pivot flags a singular N_AA.
    null: |T s| / |s| below null confirms a self-stress s.
    redundant: |<s|g>| <= redundant * |g_A| makes a self-stress redundant (no work).
    max_iter: active-set changes allowed in one solve beyond 2 Nc (a warm start
    may have to shed or admit every contact once).
    cg_rtol: relative residual of a CG solve with a reused factor.
    cg_atol: absolute 2-norm residual (units of g) at which a CG solve also
    stops; 0 for none (a gap projection sets it: its residual is the gap left).
    backward: largest normwise backward error of the rates on the contacts
    carrying force (see backward_residual); a solution beyond it raises
    LCPError (inf: unchecked; a gap projection checks its gaps instead).
    """

    force: float = 1e-10
    rate: float = 1e-10
    pivot: float = 1e-12
    null: float = 1e-9
    redundant: float = 1e-8
    max_iter: int = 500
    cg_rtol: float = 1e-11
    cg_atol: float = 0.0
    backward: float = 1e-8


@dataclass(frozen=True)
class EngineConfig:
    """Numerical parameters of the dynamics (lengths in d, times in strain units).

    max_strain_step: cap on one step's strain increment.
    max_displacement: cap on one step's largest non-affine displacement [d].
    gap_tol: a pair with gap below this is a closed contact [d].
    overlap_tol: an overlap beyond this aborts the run [d].
    hold_tol: a contact active in the last step stays closed while its gap is
    below this [d] (only reached when a projection had to be relaxed).
    skin: Verlet skin of the neighbour list [d].
    lcp: tolerances of the contact-force solve.
    reuse_factor: keep one factor across solves and steps, changed by a row
    addition or deletion per contact change, as the CG preconditioner
    (jamflow.linalg.factor.FactorCache; False: a fresh factorisation for every linear
    solve; the same results to the solver tolerance).
    shear_rate: +1 (gammadot = xi0 = 1, the units) or -1 (the mirror flow
    v_x = -y). Simulation.strain counts elapsed time (it always grows); the box
    strain, which sets the Lees-Edwards offset, moves by shear_rate per unit time.
    resync_steps: every this many steps the solver forgets its history (the factor,
    the warm starts, the neighbour list: Simulation.resync), so that the trajectory
    from there depends only on what a checkpoint holds; checkpoints are taken there.

    engine: 'exact' (event-driven, jamflow.engine.simulation) or 'stepped' (jamflow.engine.stepped).
    strain_step: the stepped engine's strain per step (max_strain_step and max_displacement cap the
    exact engine's steps between collisions, and its stretches near jams in the stepped one).

    The first six are the user's settings (``user_settings``): the command line's
    flags and the scene schema's ``engine`` entries are made from their fields.
    """

    # step caps: below MIN_STEP a run never ends; a displacement beyond skin / 2 would outrun the neighbour list
    max_strain_step: float = field(default=1e-2, metadata=_user("cap on one step's strain increment", "strain",
                                                                Bound("number", MIN_STEP, 1.0)))
    max_displacement: float = field(default=3e-3, metadata=_user("cap on one step's largest relative displacement",
                                                                 "d", Bound("number", MIN_STEP, 0.1)))
    # tolerances, far below the particle size: a closed contact's gap at most the hold band HOLD_TOL (gap_tol
    # 10 closed contacts across 0.29 d gaps), an overlap at most 1e-3 d (hard spheres)
    gap_tol: float = field(default=1e-9, metadata=_user("gap below which a pair is in contact", "d",
                                                        Bound("number", 0.0, HOLD_TOL, lo_open=True)))
    overlap_tol: float = field(default=1e-7, metadata=_user("overlap that aborts the run", "d",
                                                            Bound("number", 0.0, 1e-3, lo_open=True)))
    # the engine that moves the particles (forces at sampled states are the exact LCP's in both)
    engine: str = field(default="exact", metadata=_user(
        "engine that moves the particles: `exact` (event-driven) or `stepped` (fixed strain steps, "
        "jamflow.engine.stepped)", "", Bound("choice", choices=ENGINES)))
    strain_step: float = field(default=STRAIN_STEP, metadata=_user("the stepped engine's strain step", "strain",
                                                                   Bound("number", MIN_STEP, 0.1)))
    hold_tol: float = HOLD_TOL
    skin: float = 0.3
    lcp: LCPTolerances = field(default_factory=LCPTolerances)
    reuse_factor: bool = True
    shear_rate: float = 1.0
    resync_steps: int = 2000

    def __post_init__(self):
        if self.shear_rate not in (1.0, -1.0) or isinstance(self.shear_rate, bool):
            raise ValueError(f"engine setting shear_rate must be +1 or -1 (units gammadot = 1), "
                             f"got {self.shear_rate!r}")
        for f in user_settings():
            f.metadata["bound"].check(f"engine setting {f.name}", getattr(self, f.name))
        for name in ("hold_tol", "skin"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"engine setting {name} must be a positive number, got {value!r}")
        if isinstance(self.resync_steps, bool) or not (isinstance(self.resync_steps, int) and self.resync_steps > 0):
            raise ValueError(f"engine setting resync_steps must be a positive integer, got {self.resync_steps!r}")


def user_settings() -> list:
    """The dataclass fields of EngineConfig a user may set (those with a help text), in
    declaration order: name, default, metadata["help"], metadata["unit"] and metadata["bound"]."""
    return [f for f in fields(EngineConfig) if "help" in f.metadata]


def engine_settings() -> list[Setting]:
    """The user settings as jamflow.core.bounds Settings, keyed ``engine.<name>`` (their scene keys)."""
    return [Setting(f"engine.{f.name}", f.metadata["bound"], f.default, f.metadata["unit"], f.metadata["help"])
            for f in user_settings()]


def _description(setting: Setting) -> str:
    """The schema's description of an engine setting: help, unit and default."""
    unit = f" [{setting.unit}]" if setting.unit else ""
    default = f"{setting.default:g}" if isinstance(setting.default, float) else setting.default
    return f"{setting.help}{unit} (default {default})"


def settings_schema() -> dict:
    """JSON schema of the scene's ``engine`` object: the user settings within their bounds, no other key."""
    props = {s.name: s.bound.schema() | {"description": _description(s)} for s in engine_settings()}
    return {"description": "optional overrides of the engine's numerical settings (jamflow.engine.settings)",
            "type": "object", "additionalProperties": False, "default": {}, "properties": props}
