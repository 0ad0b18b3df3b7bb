"""jamflow.bench: Benchmarks of the engine (cost, accuracy, scaling) and the precision study, with
their reports (imports every layer below).

Modules: measure, precision, report, cli."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "event_cost_floor": "measure",
    "scaling_point": "measure",
    "saved_state_simulation": "measure",
    "run": "precision",
    "summarize": "precision",
    "markdown": "report",
    "add_bench_parser": "cli",
})
