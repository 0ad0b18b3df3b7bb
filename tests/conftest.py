import pytest


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true", default=False,
                     help="also run tests marked slow (minutes each; skipped by default)")


def pytest_configure(config):
    config.addinivalue_line("markers", "smoke: runs the smoke scene of the workflow end to end (<= 3 min)")
    config.addinivalue_line("markers", "slow: several minutes; skipped unless --run-slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --run-slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
