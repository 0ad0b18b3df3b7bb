"""Scenes of the Snakemake workflow: loading, validation, run lists, provenance.

A scene is ``config/scenes/<scene>.yaml``; top-level keys of the Snakemake config
other than ``scene`` override the scene's (a deep merge; the strings nested in an override,
which is how Snakemake's ``--config`` hands them over, are read as YAML scalars). The scene
file and the overrides are bounded in size first (``read_yaml``, ``bound_document``); the
merged dict is validated against ``workflow/schemas/scene.schema.yaml``
(``snakemake.utils.validate``, which also fills defaults) and a few physical checks, no run
asked for twice among them; any problem is one line, raised as ``ConfigError``.
"""
from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import yaml

from jamflow.core.bounds import MAX_RUNS, RELATIONS
from jamflow.core.errors import ConfigError
from jamflow.core.provenance import provenance as core_provenance
from jamflow.core.sources import import_closure
from jamflow.core.table_files import SCENE_KEYS

SCHEMA = Path("workflow") / "schemas" / "scene.schema.yaml"
SCENES = Path("config") / "scenes"

# Densest packings (hexagonal / FCC): a phi above these is impossible for hard particles.
PHI_MAX = {2: math.pi / (2 * math.sqrt(3)), 3: math.pi / (3 * math.sqrt(2))}

# The modules whose functions each stage's command calls (paths in the package; the argument
# parsing that leads there, jamflow.cli and jamflow.pipeline.commands, is not counted); the stage's
# sources (rule inputs: editing one reruns that stage) are their import closure within the package
# (stage_sources), found by reading every import statement, those inside functions included.
STAGE_ENTRIES = {
    "runs": ["pipeline/runs.py", "pipeline/batches.py"],
    "prune": ["pipeline/analyses.py", "pipeline/batches.py"],
    "spectra": ["pipeline/analyses.py", "pipeline/batches.py"],
    "flow_analysis": ["pipeline/analyses.py"],
    "aggregate": ["pipeline/aggregate.py", "analysis/table1.py", "analysis/table1_notes.py"],
    "figures": ["pipeline/figures.py"],
    "jamming_strains": ["analysis/jamming_strains.py", "pipeline/aggregate.py"],
    "finite_size": ["analysis/finite_size.py", "pipeline/aggregate.py"],
    "bench_measure": ["bench/measure.py"],
    "bench_report": ["bench/report.py", "bench/cli.py"],
    "bench_estimators": ["bench/estimator_errors.py", "bench/cli.py"],
    "precision": ["bench/precision.py"],
}


def stage_sources(stage: str, src_dir) -> list[str]:
    """Paths of the source files of a stage: the import closure of its STAGE_ENTRIES."""
    return [str(Path(src_dir) / name) for name in import_closure(STAGE_ENTRIES[stage], src_dir)]


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _typed_leaves(value):
    """``value`` (an override from Snakemake's ``--config key={...}``, whose nested values its
    YAML BaseLoader leaves as strings) with each string inside it read as a scene file reads the
    scalar: '0' -> 0, '0.05' -> 0.05, 'true' -> True, 'null' -> None, and '1e-4' -> 0.0001 (a
    float to Python, a string to YAML 1.1); any other string stays. Dicts and lists are new."""
    if isinstance(value, dict):
        return {key: _typed_leaves(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_typed_leaves(item) for item in value]
    return _scalar(value) if isinstance(value, str) else value


def _scalar(text: str):
    """The YAML scalar (bool, int, float or None) or Python float that ``text`` spells, else ``text``."""
    try:
        value = yaml.safe_load(text)
    except (yaml.YAMLError, RecursionError):
        return text
    if value is None or isinstance(value, (bool, int, float)):
        return value
    try:
        return float(text)
    except ValueError:
        return text


def _where(error) -> str:
    path = "/".join(str(p) for p in error.absolute_path)
    return path or "(top level)"


def _one_line(cfg: dict, schema: dict, source: str) -> str:
    """The most relevant schema error of ``cfg`` as one line."""
    best = _first_error(cfg, schema)
    if best is None:
        return f"{source}: invalid scene"
    if best.validator == "additionalProperties":
        allowed = sorted(best.schema.get("properties", {}))
        return f"{source}: {best.message} at {_where(best)} (allowed: {', '.join(allowed)})"
    return f"{source}: {_where(best)}: {best.message}"


def _section(cfg: dict, key: str):
    """The scene object holding the setting at dotted ``key`` (``spectra.omega_grid.lo`` ->
    cfg['spectra']['omega_grid']), {} when a part is absent."""
    section = cfg
    for part in key.split(".")[:-1]:
        section = section.get(part, {}) if isinstance(section, dict) else {}
    return section


def _physical_checks(cfg: dict, source: str) -> None:
    """ConfigError (one line, prefixed by ``source``) at the first check of the validated scene
    ``cfg`` that fails: two settings that bound each other (RELATIONS), a phi above the densest
    packing, an empty fit window, more than MAX_RUNS runs, a run asked for twice."""
    def fail(msg):
        raise ConfigError(f"{source}: {msg}")

    for relation in RELATIONS:  # bounds between two settings of a section (jamflow.core.bounds)
        problem = relation.problem(_section(cfg, relation.low.key))
        if problem:
            fail(f"{relation.low.key.rpartition('.')[0].replace('.', '/')}: {problem}")
    ensembles = [(f"shear_jam/ensembles/{k}", e, [e["phi"]]) for k, e in enumerate(cfg["shear_jam"]["ensembles"])]
    ensembles += [(f"flow/ensembles/{k}", e, e["phi"]) for k, e in enumerate(cfg["flow"]["ensembles"])]
    for where, ens, phis in ensembles:
        for phi in phis:
            if phi >= PHI_MAX[ens["dim"]]:
                fail(f"{where}: phi = {phi} is impossible in D = {ens['dim']} "
                     f"(densest packing {PHI_MAX[ens['dim']]:.4f})")
    for name in ("theta_window", "omega_p_window", "p_dz_window"):
        lo, hi = cfg["fits"].get(name, [None, None])
        if lo is not None and hi is not None and lo >= hi:
            fail(f"fits/{name}: [{lo}, {hi}] is empty")
    runs = 0
    for where, ens, phis in ensembles:
        spec = ens["seeds"]
        runs += len(phis) * (int(spec["count"]) if isinstance(spec, dict) else len(spec))
        if runs > MAX_RUNS:
            fail(f"{where}: the scene asks for more than {MAX_RUNS} runs")
    for kind in ("shear_jam", "flow"):  # a shear-jam run and a flow run of one seed are two runs
        _refuse_runs_twice([(w, e, phis) for w, e, phis in ensembles if w.startswith(kind + "/")], fail)


def _refuse_runs_twice(ensembles, fail) -> None:
    """``fail`` (one line) at the first run that two entries of ``ensembles`` ([(where, ensemble,
    its phi values)], one kind of run) both ask for: equal (dim, n, phi), exactly, and a seed in
    common; a phi given twice in one flow ensemble is such a pair. Its files would be made by
    two jobs and counted twice by the aggregates."""
    seen: dict[str, list[tuple[str, set]]] = {}  # ensemble name -> [(where given, its seeds)]
    for where, ens, phis in ensembles:
        seeds = set(seed_list(ens["seeds"]))
        for k, phi in enumerate(phis):
            here = f"{where}/phi/{k}" if isinstance(ens["phi"], list) else where
            name = ensemble_name(ens["dim"], ens["n"], phi)
            for other, theirs in seen.setdefault(name, []):
                if seeds & theirs:
                    fail(f"{here}: {name} seed {min(seeds & theirs)} is run by {other} too (the same run twice)")
            seen[name].append((here, seeds))


MAX_YAML_BYTES = 4_000_000
"""Largest YAML file read (a scene listing MAX_RUNS seeds of 19 digits is ~2.1 MB; the paper's ~2 kB)."""

MAX_NODES = 2 * MAX_RUNS
"""Most values (mappings, lists and scalars, an alias counted as often as it is used) a scene
or its overrides may hold: room for MAX_RUNS seeds listed one by one, while a YAML alias bomb
(a few lines that expand to 10**9 values) is refused before anything walks it."""


def read_yaml(path, what: str) -> dict:
    """The mapping in the YAML file ``path`` (``what`` names it in errors: 'a scene');
    ConfigError (one line) when it is missing, larger than MAX_YAML_BYTES, not UTF-8, not YAML,
    nested too deeply, not a mapping, or holds more than MAX_NODES values (``bound_document``)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: {what} file not found")
    if path.stat().st_size > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: {what} file is larger than {MAX_YAML_BYTES} bytes")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be {what}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: {what} must be a mapping")
    bound_document(data, str(path))
    return data


def bound_document(value, source: str) -> None:
    """ConfigError (one line, prefixed by ``source``) when ``value`` (nested dicts and lists, as
    YAML builds them) holds more than MAX_NODES values once its aliases are expanded, or holds
    itself (a recursive alias). Counts each shared object once (time linear in the document's
    text), so that what walks the expanded value afterwards is bounded."""
    sizes: dict[int, int] = {}  # id -> expanded size of a container counted already
    open_ = set()  # ids of the containers being counted (a cycle comes back to one)

    def size(item) -> int:
        if not isinstance(item, (dict, list)):
            return 1
        if id(item) in sizes:
            return sizes[id(item)]
        if id(item) in open_:
            raise ConfigError(f"{source}: a value contains itself (a recursive YAML alias)")
        open_.add(id(item))
        total = 1 + sum(size(child) for child in (item.values() if isinstance(item, dict) else item))
        open_.discard(id(item))
        if total > MAX_NODES:
            raise ConfigError(f"{source}: more than {MAX_NODES} values (YAML aliases expanded)")
        sizes[id(item)] = total
        return total

    size(value)


def validate_config(cfg: dict, schema_path, source: str) -> None:
    """Check ``cfg`` against the YAML JSON-schema at ``schema_path`` and fill its defaults
    in place (snakemake.utils.validate); every number must be finite. ConfigError (one
    line, prefixed by ``source``) otherwise."""
    from snakemake.utils import validate

    _finite_numbers(cfg, source)  # a schema's bounds let NaN through (every comparison is false)
    try:
        validate(cfg, str(schema_path), set_default=True)
    except Exception:
        raise ConfigError(_one_line(cfg, yaml.safe_load(Path(schema_path).read_text()), source)) from None


def load_scene(config: dict, root, scene: str | None = None) -> dict:
    """The validated scene ``scene`` (default: config['scene']) of the checkout at ``root``, with
    config overrides applied. A scene that is not there is a ConfigError naming the folder looked
    in, with the scenes found there, or, when it holds none, how to name a checkout (--root)."""
    root = Path(root)
    name = scene or config.get("scene")
    if not name:
        raise ConfigError("config: no scene given (set scene: smoke|default|paper)")
    path = root / SCENES / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (root / SCENES).glob("*.yaml"))
        if not known:  # an installed package without its checkout, or a root that is not one
            raise ConfigError(f"config: unknown scene {name!r}: no scene files in {root / SCENES} (the scenes "
                              f"are in a checkout of jamflow; name one with --root, e.g. jamflow plan --root CHECKOUT)")
        raise ConfigError(f"config: unknown scene {name!r} in {root / SCENES} (known: {', '.join(known)})")
    base = read_yaml(path, "a scene")
    overrides = {k: v for k, v in config.items() if k != "scene"} if scene is None or scene == config.get("scene") \
        else {}
    bound_document(overrides, "config overrides")
    cfg = _merge(base, {k: _typed_leaves(v) if isinstance(v, (dict, list)) else v for k, v in overrides.items()})
    cfg["scene"] = name
    source = str(path.relative_to(root)) + (" + config overrides" if overrides else "")
    validate_config(cfg, root / SCHEMA, source)
    _check_engine(cfg["engine"], source)
    _physical_checks(cfg, source)
    return cfg


def _check_engine(engine: dict, source: str) -> None:
    """The scene's engine overrides against EngineConfig's user settings (one line)."""
    from jamflow.engine.settings import settings_schema

    schema = settings_schema()
    if _first_error(engine, schema) is not None:
        raise ConfigError(_one_line(engine, schema, f"{source}: engine"))


def _first_error(value, schema):
    """jsonschema's best-matching validation error of ``value``, None when it is valid."""
    import jsonschema

    return jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(schema).iter_errors(value))


def _finite_numbers(value, source: str, where: str = "") -> None:
    """Raise ConfigError (one line) at the first float anywhere in ``value`` (nested dicts
    and lists) that is NaN or infinite."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{source}: {where or 'value'} = {value} is not a finite number")
    if isinstance(value, dict):
        for key, item in value.items():
            _finite_numbers(item, source, f"{where}.{key}" if where else str(key))
    elif isinstance(value, (list, tuple)):
        for k, item in enumerate(value):
            _finite_numbers(item, source, f"{where}[{k}]")


def seed_list(spec) -> list[int]:
    """Seeds of an ensemble: {first, count} or a list."""
    if isinstance(spec, dict):
        return list(range(int(spec["first"]), int(spec["first"]) + int(spec["count"])))
    return [int(s) for s in spec]


def ensemble_name(dim: int, n: int, phi: float) -> str:
    """Folder name of an ensemble, e.g. D2_N32_phi0.82. phi is written by ``repr`` (the
    shortest decimal that reads back as the same float), so two ensembles of different phi
    never share a folder (0.8200001 is not 0.82) and a phi like 0.62 keeps its short name. The
    name only names an ensemble: the scene (``ensembles``) and a run's state file header say
    what it is."""
    return f"D{int(dim)}_N{int(n)}_phi{float(phi)!r}"


def ensembles(cfg: dict) -> dict[str, dict]:
    """{name: {dim, n, phi}} of every ensemble of the scene (shear-jam and flow, one per flow
    phi), the values exactly as the scene gives them: what a job of the ensemble named
    ``name`` (a folder, a {ens} wildcard) runs."""
    out: dict[str, dict] = {}
    for e, phi in _systems(cfg, "shear_jam") + _systems(cfg, "flow"):
        params = {"dim": int(e["dim"]), "n": int(e["n"]), "phi": float(phi)}
        name = ensemble_name(**params)
        if out.setdefault(name, params) != params:  # cannot happen: repr round-trips
            raise ConfigError(f"scene {cfg.get('scene')}: ensembles {out[name]} and {params} share the name {name}")
    return out


def _systems(cfg: dict, kind: str) -> list[tuple[dict, float]]:
    """[(ensemble entry, phi), ...] of the scene's ``kind`` ('shear_jam' or 'flow') runs, one
    per phi of a flow entry, in scene order."""
    if kind == "shear_jam":
        return [(e, e["phi"]) for e in cfg["shear_jam"]["ensembles"]]
    return [(e, phi) for e in cfg["flow"]["ensembles"] for phi in e["phi"]]


def _seeds_by_ensemble(cfg: dict, kind: str) -> dict[str, list[int]]:
    """{ensemble name: seeds} of the scene's ``kind`` runs; entries of one name (equal dim, n,
    phi; their seeds never overlap, _refuse_runs_twice) pool their seeds, in scene order."""
    out: dict[str, list[int]] = {}
    for e, phi in _systems(cfg, kind):
        out.setdefault(ensemble_name(e["dim"], e["n"], phi), []).extend(seed_list(e["seeds"]))
    return out


def ensemble(cfg: dict, name: str) -> dict:
    """{dim, n, phi} of the scene's ensemble named ``name`` (``ensembles``); ValueError when the
    scene has none of that name (a name is never read back into parameters)."""
    known = ensembles(cfg)
    if name not in known:
        raise ValueError(f"scene {cfg.get('scene')}: no ensemble named {name} (the scene's: {', '.join(known)})")
    return known[name]


ENSEMBLE_PATTERN = re.compile(r"D[23]_N\d+_phi[0-9.e-]+")
"""An ensemble's folder name (``ensemble_name``; an exponent only for phi < 1e-4)."""


def ensemble_of(path) -> str:
    """The ensemble of a run's file: the name of its nearest folder named like an
    ensemble (ValueError if none is). A name, not parameters: those are in the run's state
    file header (or the scene, ``ensemble``)."""
    for folder in Path(path).parents:
        if ENSEMBLE_PATTERN.fullmatch(folder.name):
            return folder.name
    raise ValueError(f"{path}: no folder of the path names an ensemble (like D3_N64_phi0.62)")


def jam_batches(cfg: dict) -> list[dict]:
    """[{ens, dim, n, phi, batch, seeds}, ...]: the scene's shear-jam runs in jobs of
    ``shear_jam.runs_per_job`` consecutive seeds of an ensemble (jamflow.pipeline.batches);
    ``batch`` names a job by its first and last seed, e.g. '1-10'."""
    per_job = int(cfg["shear_jam"].get("runs_per_job", 1))
    out = []
    for e in cfg["shear_jam"]["ensembles"]:
        seeds = seed_list(e["seeds"])
        for k in range(0, len(seeds), per_job):
            chunk = seeds[k:k + per_job]
            out.append({"ens": ensemble_name(e["dim"], e["n"], e["phi"]), "dim": e["dim"], "n": e["n"],
                        "phi": e["phi"], "batch": f"{chunk[0]}-{chunk[-1]}", "seeds": chunk})
    return out


def shear_jam_runs(cfg: dict) -> list[dict]:
    """[{ens, dim, n, phi, batch, seed}, ...] of the scene's shear-jam runs (``jam_batches``)."""
    return [{k: v for k, v in b.items() if k != "seeds"} | {"seed": s} for b in jam_batches(cfg) for s in b["seeds"]]


def flow_runs(cfg: dict) -> list[dict]:
    """[{ens, dim, n, phi, seed}, ...] of the scene's flow runs (one ensemble per phi)."""
    return [{"ens": ensemble_name(e["dim"], e["n"], phi), "dim": e["dim"], "n": e["n"], "phi": phi, "seed": s}
            for e in cfg["flow"]["ensembles"] for phi in e["phi"] for s in seed_list(e["seeds"])]


def provenance(cfg: dict) -> dict:
    """The provenance record of a scene's outputs (jamflow.core.provenance) with the scene
    and the seeds of every ensemble."""
    seeds = {kind: _seeds_by_ensemble(cfg, kind) for kind in ("shear_jam", "flow")}
    return core_provenance(config=cfg) | {"scene": cfg["scene"], "seeds": seeds}


CONFIG_PARTS = {
    "runs": ("engine",),
    "jammed_forces": ("fits",),
    "flow_forces": ("fits", "spectra.p_bins"),
    "dos": ("spectra", "fits.n_boot"),
    "fits": ("fits", "spectra.p_bins"),
}
"""The keys (a section, or ``section.setting``) that each part of a scene holds beyond SCENE_KEYS
(the runs, whose seeds every output's provenance names; the runs' part also names the engine
that made them, for Table 1's sources). The workflow writes each part to
results/<scene>/config/<part>.json, the input of the stages that read it, so that a change of
another key (``description``, ``spectra.delta`` for the fits) reruns none of them."""


def config_part(cfg: dict, part: str) -> dict:
    """The part ``part`` of the validated scene ``cfg`` (CONFIG_PARTS): SCENE_KEYS and its keys."""
    out = {key: cfg[key] for key in SCENE_KEYS}
    for key in CONFIG_PARTS[part]:
        section, _, name = key.partition(".")
        if not name:
            out[section] = cfg[section]
        elif name in cfg[section]:
            out.setdefault(section, {})[name] = cfg[section][name]
    return out


def schema_at(schema: dict, key: str) -> tuple[dict, bool]:
    """The fragment of the scene schema ``schema`` that validates the setting at ``key``
    (jamflow.core.bounds: dotted, ``[]`` for a list's items; ``$ref`` followed) and whether the
    scene must give it (its object's ``required``, for a list's items the list's). KeyError when
    the schema has no such place."""
    node, required = schema, True

    def resolved(fragment: dict) -> dict:
        ref = fragment.get("$ref", "")
        return schema["definitions"][ref.rpartition("/")[2]] if ref else fragment

    for part in key.split("."):
        name = part.removesuffix("[]")
        required = required and name in node.get("required", ())
        node = resolved(node["properties"][name])
        if part.endswith("[]"):
            node = resolved(node["items"])
    return node, required


def settings_rows(root) -> list[str]:
    """config/README.md's table rows of every setting with bounds: the scene's
    (jamflow.core.bounds.SCENE_SETTINGS, 'required' when the schema at ``root`` says so) and the
    engine's, each ``| `key` | bounds | help [unit] | default |``."""
    from jamflow.core.bounds import SCENE_SETTINGS
    from jamflow.engine.settings import engine_settings

    schema = yaml.safe_load((Path(root) / SCHEMA).read_text())
    rows = []
    for key, setting in list(SCENE_SETTINGS.items()) + [(s.key, s) for s in engine_settings()]:
        required = key in SCENE_SETTINGS and schema_at(schema, key)[1]
        default = setting.default
        shown = "required" if required else "—" if default is None else f"`{default}`" if isinstance(default, str) \
            else f"{default:g}"
        unit = f" [{setting.unit}]" if setting.unit else ""
        rows.append(f"| `{key}` | {setting.bound.text()} | {setting.help}{unit} | {shown} |")
    return rows
