"""The settings of runs and analyses, written once: for each its default, unit, bounds (the
physical ones, upper bounds included) and help text. The command line's flags
(jamflow.pipeline.arguments), the scene schema (workflow/schemas/scene.schema.yaml: a test holds
its bounds and defaults equal to these), config/README.md's table (``jamflow workflow
settings-table`` prints its rows) and the analysis functions' defaults read them here; the
engine's settings carry a Bound in their field metadata (jamflow.engine.settings).

A scene key is a dotted path in the scene (``prune.m_dense``); ``[]`` marks the items of a list
(``spectra.delta_z[]``: each delta z). Units: d = 1 (small diameter), strain = time (gammadot = 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Bound:
    """The values a setting may take: ``kind`` 'integer', 'number' (finite float) or 'choice'
    (one of ``choices``); numbers between ``lo`` and ``hi`` (None: unbounded), each end
    excluded when ``lo_open`` / ``hi_open``; integers a multiple of ``multiple_of`` if set."""

    kind: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    multiple_of: int | None = None
    choices: tuple = ()

    def text(self) -> str:
        """The bounds in words, e.g. 'even integer 4–200000', 'number in (0, 10]', '`a` or `b`'."""
        if self.kind == "choice":
            return " or ".join(f"`{c}`" for c in self.choices)
        name = ("even " if self.multiple_of == 2 else "") + self.kind
        if self.lo is None or self.hi is None:
            end, value, open_ = ("lo", self.lo, self.lo_open) if self.hi is None else ("hi", self.hi, self.hi_open)
            sign = {("lo", True): ">", ("lo", False): "≥", ("hi", True): "<", ("hi", False): "≤"}[end, open_]
            return f"{name} {sign} {_num(value)}" if value is not None else name
        if self.kind == "integer" and not (self.lo_open or self.hi_open):
            return f"{name} {_num(self.lo)}–{_num(self.hi)}"
        return f"{name} in {'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}{')' if self.hi_open else ']'}"

    def problem(self, value) -> str | None:
        """Why ``value`` is not allowed (a phrase), None when it is."""
        if self.kind == "choice":
            return None if value in self.choices else f"expected {self.text()}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"expected {self.text()}"
        if self.kind == "integer" and not float(value).is_integer() or not math.isfinite(value):
            return f"expected {self.text()}"
        below = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        above = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if below or above or (self.multiple_of and value % self.multiple_of):
            return f"expected {self.text()}"
        return None

    def check(self, name: str, value):
        """``value`` when allowed, else ValueError (one line naming ``name``)."""
        problem = self.problem(value)
        if problem:
            raise ValueError(f"{name} = {value!r}: {problem}")
        return value

    def schema(self) -> dict:
        """The JSON-schema keywords of these bounds (type, minimum, exclusiveMaximum, ...)."""
        if self.kind == "choice":
            return {"type": "string", "enum": list(self.choices)}
        out: dict[str, Any] = {"type": self.kind}
        if self.lo is not None:
            out["exclusiveMinimum" if self.lo_open else "minimum"] = self.lo
        if self.hi is not None:
            out["exclusiveMaximum" if self.hi_open else "maximum"] = self.hi
        if self.multiple_of:
            out["multipleOf"] = self.multiple_of
        return out


def _num(value) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


@dataclass(frozen=True)
class Setting:
    """One setting: ``key`` (its scene path, or a bare name for a flag only), ``bound``,
    ``default`` (None: none, the caller must give it), ``unit`` ('' if dimensionless), ``help``."""

    key: str
    bound: Bound
    default: Any
    unit: str
    help: str

    @property
    def name(self) -> str:
        """The last part of the key: the CLI flag (``--min-strain``) and the error messages' name."""
        return self.key.rsplit(".", 1)[-1].removesuffix("[]")

    def check(self, value):
        """``value`` when allowed, else ValueError (one line)."""
        return self.bound.check(self.name, value)


@dataclass(frozen=True)
class Relation:
    """Two settings of one object (a scene section, a command's flags) that bound each other:
    ``low`` < ``factor`` * ``high`` (``strict``) or <=."""

    low: Setting
    high: Setting
    strict: bool
    factor: float = 1.0
    why: str = ""

    def problem(self, values: dict) -> str | None:
        """Why ``values`` ({name: value}) break the relation (a phrase), None when they do not or
        when either value is absent (None)."""
        lo, hi = values.get(self.low.name), values.get(self.high.name)
        if lo is None or hi is None or (lo < self.factor * hi if self.strict else lo <= self.factor * hi):
            return None
        scale = f"{_num(self.factor)} × " if self.factor != 1 else ""
        return (f"{self.low.name} ({lo!r}) must be {'below' if self.strict else 'at most'} {scale}{self.high.name} "
                f"({hi!r}){self.why}")


INT, NUM = "integer", "number"
STRAIN_MAX = 1e4
"""Largest strain of a run [strain]: at the default step cap (1e-2) at least 1e6 steps (the paper: 20)."""
MAX_PARTICLES = 200_000
"""Largest N a run accepts (100x the largest measured, 3D N = 2000): above it the neighbour list
and the contact operator outgrow a workstation, and a typo such as N = 1e9 would allocate until
killed (read by jamflow.engine.packing)."""
PHI_MIN = 1e-3
"""Smallest packing fraction a run accepts: a box of N particles at phi grows as (N / phi)^(1/D),
and its cell list with it (phi = 1e-10 ran out of memory; read by jamflow.engine.packing)."""
MAX_SAMPLES = 100_000
"""Most snapshots one flow run keeps (each holds positions and contact forces: ~0.1 MB at
N = 1000); it also keeps the sampling step far above the float spacing of the strain (read by
jamflow.engine.protocols)."""
MAX_RUNS = 100_000
"""Most shear-jam and flow runs a scene may ask for (the paper scene has ~800)."""
DELTA_Z_TOP = 6.0
"""delta z <= z_c <= 2 D <= 6: the largest excess coordination."""

N = Setting("n", Bound(INT, 2, MAX_PARTICLES, multiple_of=2), None, "",
            "number of particles N (half small, half large)")
PHI = Setting("phi", Bound(NUM, PHI_MIN, 1.0, hi_open=True), None, "",
              "packing fraction (below the densest packing of D, checked apart)")
MIN_STRAIN = Setting("shear_jam.min_strain", Bound(NUM, 0.0, STRAIN_MAX), 2.0, "strain",
                     "a state jammed before this strain is counted `jammed_early` and not analysed (paper: 2)")
MAX_STRAIN = Setting("shear_jam.max_strain", Bound(NUM, 0.0, STRAIN_MAX, lo_open=True), 20.0, "strain",
                     "a run not jammed by this strain is `unjammed`")
TARGET_JAMMED = Setting("shear_jam.target_jammed", Bound(INT, 0, MAX_RUNS), 0, "",
                        "states wanted; `summary.json` reports whether it was met and the seeds it would take")
RUNS_PER_JOB = Setting("shear_jam.runs_per_job", Bound(INT, 1, MAX_RUNS), 1, "",
                       "consecutive seeds of an ensemble run in one job, one process (each process costs ~3 CPU s "
                       "before its first event); its prune and spectra jobs take the same seeds")
TRANSIENT = Setting("flow.transient", Bound(NUM, 0.0, STRAIN_MAX), 1.0, "strain",
                    "strain discarded before sampling")
STRAIN = Setting("flow.strain", Bound(NUM, 0.0, STRAIN_MAX, lo_open=True), None, "strain",
                 "sampled strain after the transient")
SAMPLE_EVERY = Setting("flow.sample_every", Bound(NUM, 0.0, STRAIN_MAX, lo_open=True), None, "strain",
                       f"strain between snapshots (at most the sampled strain, ≤ {MAX_SAMPLES} snapshots per run)")
M_DENSE = Setting("prune.m_dense", Bound(INT, 0, 10**6), 20, "", "every m (contacts removed) up to this")
N_LOG = Setting("prune.n_log", Bound(INT, 0, 10_000), 25, "", "log-spaced m values above `m_dense`")
DELTA_Z_MAX = Setting("prune.delta_z_max", Bound(NUM, 0.0, DELTA_Z_TOP, lo_open=True), 1.0, "",
                      "largest delta z = 2m/N' of the m grid")
SINGULAR_TOL = Setting("prune.singular_tol", Bound(NUM, 0.0, 1.0, lo_open=True, hi_open=True), 1e-12,
                       "", "omega_min² / lambda_max below which N is singular (not stable)")
DELTA_Z = Setting("spectra.delta_z[]", Bound(NUM, 0.0, DELTA_Z_TOP, lo_open=True), None, "",
                  "each delta z of the constructed configurations whose full spectrum of N is kept (Fig. 2)")
P_BINS = Setting("spectra.p_bins", Bound(INT, 1, 1000), 4, "",
                 "pressure bins of the densities of states and of P(f/p)")
OMEGA_LO = Setting("spectra.omega_grid.lo", Bound(NUM, 0.0, 100.0, lo_open=True), 1e-4, "",
                   "lowest omega of the log-spaced bins of D(omega) (below `hi`)")
OMEGA_HI = Setting("spectra.omega_grid.hi", Bound(NUM, 0.0, 100.0, lo_open=True), 3.0, "",
                   "highest omega of the bins of D(omega)")
OMEGA_BINS = Setting("spectra.omega_grid.n_bins", Bound(INT, 2, 10_000), 60, "", "number of bins of D(omega)")
DELTA = Setting("spectra.delta", Bound(NUM, 0.0, 2.0), 0.35, "", "omega is rescaled by p^delta in Fig. 2b")
N_BOOT = Setting("fits.n_boot", Bound(INT, 0, 100_000), 1000, "",
                 "bootstrap resamples (of runs or states) for every CI")
THETA_M_MAX = Setting("fits.theta_m_max", Bound(INT, 2, 1000), 20, "",
                      "largest m (weakest contacts) of theta's eq. 6 estimate from order statistics (f* of the m-th "
                      "weakest force ~ delta z^(1/(1+theta)))")
THETA_FOR_TABLE = Setting("fits.theta_for_table", Bound("choice", choices=("order_statistics", "tail_fit")),
                          "order_statistics", "",
                          "which theta Table 1's prediction column uses: eq. 6's order statistics at `theta_m_max`, "
                          "or the tail fit over `theta_window`")
FSTAR_U_HI = Setting("fits.fstar_u_hi", Bound(NUM, 0.0, 10.0, lo_open=True), 0.5, "",
                     "upper edge of the low tail, in f/f*, over which the pressure bins' P(f/p) are collapsed for "
                     "kappa and chi")
JOBS = Setting("jobs", Bound(INT, 1, 1024), 1, "processes", "runs at once")

SCENE_SETTINGS: dict[str, Setting] = {
    "shear_jam.ensembles[].n": N, "shear_jam.ensembles[].phi": PHI, "flow.ensembles[].n": N,
    "flow.ensembles[].phi[]": PHI}
SCENE_SETTINGS |= {
    s.key: s for s in (MIN_STRAIN, MAX_STRAIN, TARGET_JAMMED, RUNS_PER_JOB, M_DENSE, N_LOG, DELTA_Z_MAX, SINGULAR_TOL,
                       DELTA_Z, P_BINS, OMEGA_LO, OMEGA_HI, OMEGA_BINS, DELTA, TRANSIENT, STRAIN, SAMPLE_EVERY,
                       N_BOOT, THETA_M_MAX, THETA_FOR_TABLE, FSTAR_U_HI)}
"""scene key -> its setting (N and phi at each place an ensemble gives them)."""

RELATIONS = (
    Relation(MIN_STRAIN, MAX_STRAIN, strict=True),
    Relation(SAMPLE_EVERY, STRAIN, strict=False, why=" (no sample would be taken)"),
    Relation(STRAIN, SAMPLE_EVERY, strict=False, factor=MAX_SAMPLES, why=" (more snapshots than a run keeps)"),
    Relation(OMEGA_LO, OMEGA_HI, strict=True),
)
"""Bounds between two settings of one object: checked on a scene's sections and a command's flags."""


def relation_problems(values: dict) -> list[str]:
    """The broken RELATIONS among ``values`` ({setting name: value}; absent or None: not checked)."""
    return [p for p in (r.problem(values) for r in RELATIONS) if p]
