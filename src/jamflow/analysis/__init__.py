"""jamflow.analysis: What is measured on saved states: pruning and spectra of N, force statistics,
fits, flow snapshots and Table 1 (imports core, linalg).

Modules: prune, spectra, forces, fits, observables, flow_snapshots, table1."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "prune_file": "prune",
    "jammed_network": "prune",
    "analyze_operator": "prune",
    "default_m_grid": "prune",
    "binned_dos": "spectra",
    "delta_from_onsets": "spectra",
    "jammed_force_statistics": "forces",
    "flow_force_pdfs": "forces",
    "PowerLawFit": "fits",
    "power_law_fit": "fits",
    "scaling_fits": "fits",
    "state_summary": "observables",
    "flow_analysis": "flow_snapshots",
    "scaling": "table1",
    "table1_frame": "table1",
    "write_table1": "table1",
})
