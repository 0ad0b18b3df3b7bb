"""Outputs written whole or not at all: every command checks its output paths before any work
(check_outputs) and writes each file to a temporary in the target directory that is renamed to
its name once complete (atomic_write; atomic_write_all for the outputs of one command, all or
none). A crash, a full disk or a signal never leaves a half-written file under an output's name;
a SIGKILLed writer's temporary is removed by the next write of that output on the same host.
"""
from __future__ import annotations

import glob
import os
import socket
import tempfile
from pathlib import Path


def check_outputs(outputs, inputs=()) -> None:
    """Refuse, with one ValueError line, output paths (None entries skipped) that name a
    directory (``o.h5/``, ``o/.``: ``_names_a_directory``), an input file or the same file
    as another output, or that exist as something other than a regular file (a directory,
    a device, a FIFO): checked before any work, so that no command replaces its own input or
    a device node, or writes a file its path says is a folder. A path must come as given
    (a str): ``Path`` drops a trailing slash."""
    outputs = [str(o) for o in outputs if o is not None]
    for k, out in enumerate(outputs):
        if _names_a_directory(out):
            raise ValueError(f"output {out} names a directory, not a file")
        if os.path.lexists(out) and not os.path.isfile(out):
            raise ValueError(f"output {out} exists and is not a regular file")
        _check_writable(Path(out))
        for other in list(inputs) + outputs[:k]:
            same = os.path.realpath(out) == os.path.realpath(other) or (
                os.path.exists(out) and os.path.exists(other) and os.path.samefile(out, other))
            if same:
                what = "an input" if other in inputs else "another output"
                raise ValueError(f"output {out} is the same file as {what} ({other})")


def _names_a_directory(path: str) -> bool:
    """Whether the text of ``path`` says it is a folder: it ends in a separator, ``.`` or ``..``
    (the file system would take ``o.h5/`` for ``o.h5``, and ``rename`` write it there)."""
    return os.path.basename(path) in ("", ".", "..")


NAME_MAX = 255
"""Longest file name most file systems take (the temporary's name is longer than the output's)."""


def _check_writable(path: Path) -> None:
    """ValueError (one line) unless ``path`` can be created: its nearest existing
    ancestor is a directory in which a file can be created (tried) and its temporary's
    name fits in NAME_MAX."""
    temporary = f"{_temporary_prefix(path)}{os.getpid()}.xxxxxxxx.tmp"
    if len(temporary) > NAME_MAX:
        raise ValueError(f"output {path}: its name is too long ({len(path.name)} characters; at most "
                         f"{len(path.name) - len(temporary) + NAME_MAX} here)")
    ancestor = path.parent.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"output {path}: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"output {path}: {ancestor} is not writable")
    try:  # access() does not know every file system (/proc, some read-only mounts): try it
        fd, probe = tempfile.mkstemp(prefix=".jamflow-probe.", dir=ancestor)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(f"output {path}: cannot create a file in {ancestor} ({exc.strerror or exc})") from None


def atomic_write(path, write) -> Path:
    """Create ``path`` atomically: ``write(tmp)`` fills a temporary file in the
    same directory, which is then renamed to ``path`` with the mode a new file gets
    under the umask. On any failure the temporary file is removed and nothing appears
    under ``path``; an existing ``path`` that is not a regular file is refused."""
    return atomic_write_all([(path, write)])[0]


def atomic_write_all(items) -> list[Path]:
    """The outputs of one command, together or not at all: ``items`` (path, write)
    pairs are all written to temporaries first (as in atomic_write); only when every
    write succeeded are they renamed, and if a rename fails the outputs already renamed
    are removed again. Returns the paths."""
    paths = [Path(path) for path, _ in items]
    check_outputs(paths)
    temporaries, placed, created = [], [], []
    try:
        for path, (_, write) in zip(paths, items):
            created += _make_parents(path.parent)
            _remove_orphans(path)
            fd, tmp = tempfile.mkstemp(prefix=f"{_temporary_prefix(path)}{os.getpid()}.", suffix=".tmp",
                                       dir=path.parent)
            os.close(fd)
            temporaries.append(tmp)
            try:
                write(tmp)
            except OSError as exc:  # a full disk, a failing device: say which output
                raise OSError(exc.errno, f"writing {path}: {exc.strerror or exc}") from exc
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would survive the rename
        for path, tmp in zip(paths, temporaries):
            os.replace(tmp, path)
            placed.append(path)
    except BaseException:
        for tmp in temporaries:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for path in placed:
            path.unlink(missing_ok=True)
        for folder in reversed(created):  # the directories this write made, if they stayed empty
            try:
                folder.rmdir()
            except OSError:
                pass
        raise
    return paths


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing ancestors; the ones created, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    missing.reverse()
    for path in missing:
        path.mkdir(exist_ok=True)
    return missing


def _temporary_prefix(path: Path) -> str:
    """Start of the names of atomic_write's temporaries for ``path`` on this host; the
    writer's PID follows, so that a later write can tell an orphan from a live one."""
    return f".{path.name}.{socket.gethostname()}."


def _remove_orphans(path: Path) -> None:
    """Remove temporaries for ``path`` left by writers on this host that no longer run
    (killed by SIGKILL mid-write); those of live processes and of other hosts stay."""
    prefix = _temporary_prefix(path)
    for tmp in path.parent.glob(glob.escape(prefix) + "*.tmp"):
        pid = tmp.name[len(prefix):].split(".", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except PermissionError:  # alive, another user's
            pass


def _umask() -> int:
    """The process umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
