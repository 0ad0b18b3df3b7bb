def pytest_configure(config):
    config.addinivalue_line("markers", "smoke: runs the smoke scene of the workflow end to end (<= 3 min)")
