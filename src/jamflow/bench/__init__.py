"""jamflow.bench: Benchmarks of the engine (cost, accuracy, scaling) and the precision study, with
their reports (imports every layer below).

Modules: measure, staleness, precision, report, cli."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "measure": ["event_cost_floor", "scaling_point", "saved_state_simulation"],
    "staleness": ["staleness_curve", "refresh_bound"],
    "precision": ["run", "summarize"],
    "report": ["markdown"],
    "cli": ["add_bench_parser"],
})
