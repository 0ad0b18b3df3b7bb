"""jamflow.analysis: What is measured on saved states: pruning and spectra of N, force statistics,
fits, flow snapshots and Table 1 (imports core, linalg).

Modules: prune, spectra, forces, fits, observables, flow_snapshots, table1."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "prune": ["prune_file", "jammed_network", "analyze_operator", "default_m_grid"],
    "spectra": ["binned_dos", "delta_from_onsets", "dos_bootstrap", "onset_fit", "delta_threshold_scan",
                "plateau_onset"],
    "forces": ["jammed_force_statistics", "flow_force_pdfs"],
    "fits": ["PowerLawFit", "power_law_fit", "scaling_fits", "errors_in_variables_fit", "window_scan",
             "scaling_window_scans"],
    "observables": ["state_summary"],
    "flow_snapshots": ["flow_analysis"],
    "table1": ["scaling", "table1_frame", "write_table1"],
})
