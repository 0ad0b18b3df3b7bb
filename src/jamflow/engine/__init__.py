"""jamflow.engine: The event-driven dynamics: contact forces (LCP), pair selection, the simulation,
packings and the shear-jam and flow protocols (imports core, linalg).

Modules: simulation, contact_forces, pair_selection, packing, protocols, settings."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "simulation": ["Simulation", "StepInfo"],
    "contact_forces": ["solve_contact_forces", "LCPResult"],
    "pair_selection": ["select_pairs", "PairSelection"],
    "packing": ["isotropic_packing", "validate_request"],
    "protocols": ["shear_to_jam", "sample_flow", "Progress", "check_flow_request"],
    "settings": ["EngineConfig", "LCPTolerances", "user_settings"],
})
