"""The estimators' error table (jamflow bench estimators) and the generated sections of the docs."""
import numpy as np
import pytest

from jamflow.bench.docs_sections import replace_section
from jamflow.bench.estimator_errors import Case, error_markdown, error_table


def test_error_table_measures_bias_spread_and_coverage():
    unbiased = Case("mean of 100 normals", 0.0, "100", lambda rng: _mean_ci(rng.normal(size=100)))
    biased = Case("mean of 100 normals + 1", 0.0, "100", lambda rng: _mean_ci(1 + rng.normal(size=100)))
    table = error_table(40, cases=[unbiased, biased]).set_index("estimator")
    good, bad = table.loc["mean of 100 normals"], table.loc["mean of 100 normals + 1"]
    assert abs(good.bias) < good.ci_half_width and good.fit and 0.85 <= good.coverage <= 1.0
    assert good.sd == pytest.approx(0.1, rel=0.3) and good.ci_half_width == pytest.approx(0.196, rel=0.1)
    assert bad.bias == pytest.approx(1.0, abs=0.1) and not bad.fit and bad.coverage == 0.0
    assert "fit: |bias|" in error_markdown(table.reset_index(), {"git_commit": "abc"})


def _mean_ci(x):
    half = 1.96 * x.std(ddof=1) / np.sqrt(x.size)
    return x.mean(), x.mean() - half, x.mean() + half


def test_generated_section_is_replaced_in_place(tmp_path):
    page = tmp_path / "bench.md"
    page.write_text("# Benchmarks\n\nhand-written text\n")
    replace_section(page, "estimators", "table one", "Estimators")
    replace_section(page, "estimators", "table two")
    text = page.read_text()
    assert text.count("<!-- generated: estimators -->") == 1 and "table two" in text and "table one" not in text
    assert text.startswith("# Benchmarks\n\nhand-written text\n") and "## Estimators" in text
    page.write_text("<!-- /generated: x --> <!-- generated: x -->")
    with pytest.raises(ValueError, match="out of order"):
        replace_section(page, "x", "body")
