"""The signals that stop a command cleanly, and their handler: a light module, so that
``python -m jamflow`` installs it before the command line's modules load."""
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Signals that stop a command cleanly (a user's Ctrl-C, a scheduler's SIGTERM). SIGTERM's
handler is installed last, so a process that catches SIGTERM has both (Python catches SIGINT
from its own start-up on): what a test waits for before it signals (tests/processes.py)."""


def exit_on_signal(signum, frame):
    """SIGTERM or SIGINT unwinds like an exception, so the atomic writers remove their
    temporary files; exit status 128 + the signal's number, no traceback."""
    raise SystemExit(128 + signum)
