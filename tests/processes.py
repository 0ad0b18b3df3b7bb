"""Waiting for a started process to reach a point, measured by what it has done rather than by
the wall clock: a loaded machine (other jobs on every core) stretches start-up and runs by any
factor, so a fixed sleep may signal a process before it installed its handlers, or kill it
before its run began. Linux: reads /proc/<pid>."""
from __future__ import annotations

import os
import signal
import subprocess
import time

TIMEOUT = 300.0
"""Longest wait (wall seconds) for a point that an unloaded machine reaches in a few seconds."""


def _wait_for(proc: subprocess.Popen, reached, what: str, timeout: float) -> None:
    """Poll ``reached()`` until true; AssertionError when ``proc`` ends first or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    while not reached():
        if proc.poll() is not None:
            raise AssertionError(f"the process ended (status {proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout:g} s")
        time.sleep(0.05)


def caught_signals(pid: int) -> set[int]:
    """The signals process ``pid`` has a handler for (SigCgt of /proc/<pid>/status; empty once it is gone)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            mask = next(int(line.split()[1], 16) for line in status if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return set()
    return {k + 1 for k in range(64) if mask >> k & 1}


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds process ``pid`` has used (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime: fields 14, 15


def wait_for_handler(proc: subprocess.Popen, signum: int = signal.SIGTERM, timeout: float = TIMEOUT) -> None:
    """Until ``proc`` handles ``signum``. For ``python -m jamflow``, SIGTERM caught means the stop
    handlers are installed (jamflow._signals.STOP_SIGNALS: SIGINT's comes first; Python itself
    catches SIGINT from its start-up on, SIGTERM never)."""
    _wait_for(proc, lambda: signum in caught_signals(proc.pid), f"it handled {signal.Signals(signum).name}", timeout)


def wait_for_cpu(proc: subprocess.Popen, seconds: float, timeout: float = TIMEOUT) -> None:
    """Until ``proc`` has used ``seconds`` of CPU: as far into its work as an idle machine gets
    in about that much wall time, however loaded this one is."""
    _wait_for(proc, lambda: cpu_seconds(proc.pid) >= seconds, f"it used {seconds:g} CPU s", timeout)


def wait_for_children(proc: subprocess.Popen, count: int, timeout: float = TIMEOUT) -> list[str]:
    """Until ``proc`` has ``count`` child processes; their PIDs."""
    children: list[str] = []

    def enough() -> bool:
        children[:] = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        return len(children) >= count

    _wait_for(proc, enough, f"it had {count} child processes", timeout)
    return children


def wait_until_gone(pids, timeout: float = 60.0) -> list[str]:
    """Until none of ``pids`` runs (a zombie being reaped counts as gone); those still running then."""
    def running(pid) -> bool:
        try:
            with open(f"/proc/{pid}/stat") as stat:
                return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:
            return False

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(running(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if running(p)]
