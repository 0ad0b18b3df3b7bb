"""jamflow: hard-sphere ASM flow near jamming (Lerner, During, Wyart 2012)."""
import os
import sys

__version__ = "0.1.0"

from jamflow.core.sources import package_sources, source_digest  # noqa: E402  (standard library only)


def _numba_cache_dir() -> str:
    """numba's cache directory for this exact source tree.

    numba checks only the file of a cached function, so a compiled caller in one module
    would keep running an edited compiled callee from another (linalg.factor_kernels called
    by engine.contact_forces, say); one directory per source digest of the package (its first 16 hex digits)
    makes any edit recompile everything.
    Under JAMFLOW_NUMBA_CACHE_DIR when set, else the package's __pycache__."""
    base = os.environ.get("JAMFLOW_NUMBA_CACHE_DIR") or os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                                     "__pycache__")
    return os.path.join(base, f"numba-{source_digest(package_sources())[:16]}")


# numba reads NUMBA_CACHE_DIR when it is imported, config.CACHE_DIR when each cached function is
# defined: set whichever applies, without importing numba here (the workflow's DAG does not need it)
_CACHE_DIR = _numba_cache_dir()
if "numba" in sys.modules:
    sys.modules["numba"].config.CACHE_DIR = _CACHE_DIR
else:
    os.environ["NUMBA_CACHE_DIR"] = _CACHE_DIR
