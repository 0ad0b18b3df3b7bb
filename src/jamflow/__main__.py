"""``python -m jamflow``: the command line (jamflow.cli). SIGINT and SIGTERM are turned into
a quiet exit before the command line's modules load, so that a Ctrl-C during the imports
ends like one during a run (exit 130 / 143, no traceback). Earlier (the interpreter's start-up,
the package's ``__init__``, some 0.1 CPU s) a signal ends the process as Python's defaults do:
death by SIGTERM, KeyboardInterrupt for SIGINT."""
import signal

from jamflow._signals import STOP_SIGNALS, exit_on_signal

for _signal in STOP_SIGNALS:
    signal.signal(_signal, exit_on_signal)

from jamflow.cli import main  # noqa: E402  (after the handlers)

raise SystemExit(main())
