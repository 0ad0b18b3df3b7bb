import pytest

OPT_IN = {"slow": ("--run-slow", "several minutes; skipped unless --run-slow"),
          "slurm": ("--run-slurm", "needs a running SLURM (tools/slurm-local.sh start); skipped unless --run-slurm")}
"""marker -> (the option that runs its tests, what it means)."""


def pytest_addoption(parser):
    for option, meaning in OPT_IN.values():
        parser.addoption(option, action="store_true", default=False, help=f"also run tests that {meaning}")


def pytest_configure(config):
    config.addinivalue_line("markers", "smoke: runs the smoke scene of the workflow end to end (<= 3 min)")
    for marker, (_, meaning) in OPT_IN.items():
        config.addinivalue_line("markers", f"{marker}: {meaning}")


def pytest_collection_modifyitems(config, items):
    for marker, (option, _) in OPT_IN.items():
        if config.getoption(option):
            continue
        skip = pytest.mark.skip(reason=f"{marker}: run with {option}")
        for item in items:
            if marker in item.keywords:
                item.add_marker(skip)
