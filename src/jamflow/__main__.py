"""``python -m jamflow``: the command line (jamflow.cli). SIGINT and SIGTERM are turned into
a quiet exit before the command line's modules load, so that a Ctrl-C during the imports
ends like one during a run (exit 130 / 143, no traceback)."""
import signal


def _stop(signum, frame):
    raise SystemExit(128 + signum)


for _signal in (signal.SIGINT, signal.SIGTERM):
    signal.signal(_signal, _stop)

from jamflow.cli import main  # noqa: E402  (after the handlers)

raise SystemExit(main())
