"""jamflow.pipeline: The Snakemake workflow's side: scenes, aggregation of run files, figures and the
commands the rules call (imports every layer below).

Modules: scenes, aggregate, figures, commands, runs, analyses, arguments."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "scenes": ["load_scene", "stage_sources", "shear_jam_runs", "flow_runs"],
    "aggregate": ["outcomes_table", "summary"],
    "figures": ["draw"],
    "commands": ["add_workflow_parser"],
    "runs": ["shear_jam", "flow"],
    "analyses": ["prune", "flow_analysis"],
    "arguments": ["RUNS", "ANALYSES"],
})
