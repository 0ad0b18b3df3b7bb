"""The errors jamflow expects and reports in one line (``jamflow: error: ...``,
exit status 2): bad input, bad configuration, and numerical failures the code
detects. Anything else is a bug and keeps its traceback."""
from __future__ import annotations


class GeometryError(ValueError):
    """Raised for an invalid box or a configuration the geometry cannot handle."""


class StateFileError(ValueError):
    """A file that is not a valid jamflow state file."""


class ConfigError(ValueError):
    """A scene or benchmark configuration that cannot be run (one line)."""


class PackingError(ValueError):
    """The requested packing cannot be built by this protocol."""


class CholmodUnavailable(RuntimeError):
    """The CHOLMOD shared library could not be found or loaded (one line says why)."""


class CholmodError(RuntimeError):
    """A CHOLMOD call failed (out of memory, invalid input)."""


class LCPError(RuntimeError):
    """The active-set iteration did not converge or the KKT check failed."""


class CheckpointError(ValueError):
    """A run's checkpoint that cannot be continued: unreadable, or written by another run
    (other arguments, engine settings or engine sources)."""


class EngineError(RuntimeError):
    """A physical invariant was violated (overlap, KKT) beyond its tolerance."""


class NoFlowSample(ValueError):
    """A flow run that ended before its first snapshot; ``record``: the outcome fields it still
    reports (jammed, and jam_strain when it shear-jammed)."""

    def __init__(self, message: str, record: dict):
        super().__init__(message)
        self.record = record


EXPECTED_ERRORS = (ValueError, StateFileError, GeometryError, ConfigError, PackingError, CholmodUnavailable,
                   CholmodError, LCPError, EngineError, CheckpointError,
                   OSError)  # a file that cannot be read or written (after check_outputs' checks)
"""What the command line reports in one line; ValueError covers bad arguments."""
