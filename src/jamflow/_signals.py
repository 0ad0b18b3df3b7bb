"""The signals that stop a command cleanly, and their handler: a light module, so that
``python -m jamflow`` installs it before the command line's modules load."""
import signal

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
"""Signals that stop a command cleanly (a scheduler's SIGTERM, a user's Ctrl-C)."""


def exit_on_signal(signum, frame):
    """SIGTERM or SIGINT unwinds like an exception, so the atomic writers remove their
    temporary files; exit status 128 + the signal's number, no traceback."""
    raise SystemExit(128 + signum)
