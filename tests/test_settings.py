"""Settings written once (issue 32 item 3, issue 33 section 1): the bounds and defaults of
jamflow.core.bounds and of EngineConfig's metadata are those of the scene schema, of
config/README.md's table and of the engine's own limits."""
import re
from pathlib import Path

import pytest
import yaml

import jamflow.engine.packing as packing
import jamflow.engine.protocols as protocols
from jamflow.core import bounds
from jamflow.engine.settings import EngineConfig, engine_settings
from jamflow.pipeline.scenes import SCHEMA, schema_at, settings_rows

ROOT = Path(__file__).resolve().parents[1]
BOUND_KEYWORDS = ("type", "enum", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "multipleOf")


@pytest.mark.parametrize("key", sorted(bounds.SCENE_SETTINGS))
def test_schema_bounds_and_default_are_the_settings(key):
    setting = bounds.SCENE_SETTINGS[key]
    fragment, _ = schema_at(yaml.safe_load((ROOT / SCHEMA).read_text()), key)
    assert {k: fragment[k] for k in BOUND_KEYWORDS if k in fragment} == setting.bound.schema()
    assert fragment.get("default") == setting.default


def test_readme_table_rows_are_the_settings():
    """`jamflow workflow settings-table` prints exactly the rows config/README.md shows."""
    readme = (ROOT / "config" / "README.md").read_text().splitlines()
    rows = settings_rows(ROOT)
    keys = [re.match(r"\| `([^`]+)` \|", row).group(1) for row in rows]
    assert len(set(keys)) == len(keys) == len(bounds.SCENE_SETTINGS) + len(engine_settings())
    for key, row in zip(keys, rows):
        shown = [line for line in readme if line.startswith(f"| `{key}` |")]
        assert shown == [row], key


def test_engine_limits_are_the_settings():
    assert (bounds.MAX_PARTICLES, bounds.PHI_MIN, bounds.MAX_SAMPLES) == (
        packing.MAX_PARTICLES, packing.PHI_MIN, protocols.MAX_SAMPLES)


@pytest.mark.parametrize("setting", engine_settings(), ids=lambda s: s.name)
def test_engine_config_enforces_its_metadata_bounds(setting):
    EngineConfig(**{setting.name: setting.default})
    outside = "other" if setting.bound.kind == "choice" else setting.bound.hi * 10
    expected = re.escape(setting.bound.text())
    with pytest.raises(ValueError, match=f"engine setting {setting.name} = .*: expected {expected}"):
        EngineConfig(**{setting.name: outside})


@pytest.mark.parametrize("bound, good, bad, text", [
    (bounds.N.bound, [2, 200000], [0, 3, 200002, 2.5, True, "4"], "even integer 2–200000"),
    (bounds.PHI.bound, [1e-3, 0.99], [5e-4, 1.0, float("nan")], "number in [0.001, 1)"),
    (bounds.MIN_STRAIN.bound, [0.0, 1e4], [-1e-9, 1e4 + 1], "number in [0, 10000]"),
    (bounds.FSTAR_U_HI.bound, [10.0, 1e-9], [0.0, 10.5], "number in (0, 10]"),
    (bounds.THETA_FOR_TABLE.bound, ["tail_fit"], ["other", 1], "`order_statistics` or `tail_fit`"),
])
def test_bound_accepts_its_range_only(bound, good, bad, text):
    assert bound.text() == text
    assert [bound.problem(v) for v in good] == [None] * len(good)
    assert all(bound.problem(v) == f"expected {text}" for v in bad)
