"""jamflow.engine: The event-driven dynamics: contact forces (LCP), pair selection, the simulation,
packings and the shear-jam and flow protocols (imports core, linalg).

Modules: simulation, contact_forces, pair_selection, packing, protocols, settings."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "Simulation": "simulation",
    "StepInfo": "simulation",
    "solve_contact_forces": "contact_forces",
    "LCPResult": "contact_forces",
    "select_pairs": "pair_selection",
    "PairSelection": "pair_selection",
    "isotropic_packing": "packing",
    "validate_request": "packing",
    "shear_to_jam": "protocols",
    "sample_flow": "protocols",
    "Progress": "protocols",
    "check_flow_request": "protocols",
    "EngineConfig": "settings",
    "LCPTolerances": "settings",
    "user_settings": "settings",
})
