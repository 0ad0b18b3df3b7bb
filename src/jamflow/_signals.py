"""The signals that stop a command cleanly, and their handler: a light module, so that
``python -m jamflow`` installs it before the command line's modules load."""
import os
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Signals that stop a command cleanly (a user's Ctrl-C, a scheduler's SIGTERM). SIGTERM's
handler is installed last, so a process that catches SIGTERM has both (Python catches SIGINT
from its own start-up on): what a test waits for before it signals (tests/processes.py)."""

COMPILER_PACKAGES = ("numba", "llvmlite")
"""Packages whose Python code must not be unwound midway: numba's compiler and cache writer and
llvmlite's callbacks turn an exception into a traceback (RuntimeError: no compiled object yet)
or swallow it ('Exception ignored on calling ctypes callback function') and go on running."""


def _in_compiler(frame) -> bool:
    """Whether a frame of COMPILER_PACKAGES is on the stack of ``frame``."""
    while frame is not None:
        parts = frame.f_code.co_filename.split(os.sep)
        if any(package in parts for package in COMPILER_PACKAGES):
            return True
        frame = frame.f_back
    return False


def exit_on_signal(signum, frame):
    """SIGTERM or SIGINT unwinds like an exception, so the atomic writers remove their
    temporary files; exit status 128 + the signal's number, no traceback. Inside numba's
    compiler (a first call on a cold cache: up to a minute) the process ends at once instead,
    with the same status and a one-line notice: as after a SIGKILL, a temporary file it was
    writing (none is, while a kernel compiles) is an orphan that the next write removes."""
    if _in_compiler(frame):
        os.write(2, f"jamflow: terminated ({signal.Signals(signum).name})\n".encode())
        os._exit(128 + signum)
    raise SystemExit(128 + signum)
