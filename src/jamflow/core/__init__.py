"""jamflow.core: Geometry, contact networks, the state file and the tables: what every other layer
builds on (imports nothing of jamflow but itself).

Modules: geometry, network, state_file, table_files, keys, errors, provenance, bounds, and two
services of every layer: atomic (outputs written whole or not at all) and sources (the package's
import closure and the one source digest)."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "geometry": ["Box", "wrap", "separations", "neighbour_pairs", "gaps", "max_overlap"],
    "network": ["Network", "build_network", "coordination", "stress", "contact_operator", "apply_T"],
    "state_file": ["State", "read_state", "read_header", "read_samples", "write_states"],
    "atomic": ["atomic_write", "atomic_write_all", "check_outputs"],
    "sources": ["source_digest", "package_sources", "import_closure"],
    "table_files": ["write_csv", "read_csv_meta", "read_table", "read_json", "write_json", "write_text"],
    "keys": ["positions_in", "member", "lookup"],
    "errors": [
        "EXPECTED_ERRORS", "GeometryError", "StateFileError", "ConfigError", "PackingError",
        "CholmodUnavailable", "CholmodError", "LCPError", "EngineError"],
    "provenance": ["git_commit", "config_hash"],
})
