"""jamflow.pipeline: The Snakemake workflow's side: scenes, aggregation of run files, figures and the
commands the rules call (imports every layer below).

Modules: scenes, aggregate, figures, commands, runs, analyses, arguments."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "load_scene": "scenes",
    "stage_sources": "scenes",
    "shear_jam_runs": "scenes",
    "flow_runs": "scenes",
    "outcomes_table": "aggregate",
    "summary": "aggregate",
    "draw": "figures",
    "add_workflow_parser": "commands",
    "shear_jam": "runs",
    "flow": "runs",
    "prune": "analyses",
    "flow_analysis": "analyses",
    "RUNS": "arguments",
    "ANALYSES": "arguments",
})
