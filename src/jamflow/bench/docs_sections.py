"""Generated sections of the Markdown docs: a benchmark's table goes into a page between the
markers ``<!-- generated: NAME -->`` and ``<!-- /generated: NAME -->``, written by the command
that measured it, never typed. Everything outside the markers is left as it is."""
from __future__ import annotations

import re
from pathlib import Path


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- generated: {name} -->", f"<!-- /generated: {name} -->"


def replace_section(path, name: str, body: str, title: str | None = None) -> None:
    """Put ``body`` between the markers of section ``name`` in the Markdown file ``path``
    (written atomically). A page without the markers gets the section appended, under
    ``## title`` when given. ValueError for a name that is not a word or a page whose markers
    are out of order."""
    from jamflow.core.table_files import write_text

    if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise ValueError(f"generated section name {name!r}: letters, digits, '_' and '-' only")
    path = Path(path)
    text = path.read_text() if path.is_file() else ""
    begin, end = _markers(name)
    block = f"{begin}\n{body.rstrip()}\n{end}"
    if begin in text or end in text:
        i, j = text.find(begin), text.find(end)
        if i < 0 or j < i:
            raise ValueError(f"{path}: the markers of generated section {name!r} are missing or out of order")
        text = text[:i] + block + text[j + len(end):]
    else:
        heading = f"## {title}\n\n" if title else ""
        text = text.rstrip() + ("\n\n" if text.strip() else "") + heading + block + "\n"
    write_text(path, text)
