"""The package's own sources: which files a module needs (its import closure within the
package) and the one digest of a set of source files.

The digest names what was computed by which code: the numba cache directory (one per digest
of the whole package, jamflow/__init__.py), a checkpoint's identity (the engine's subpackages,
jamflow.engine.checkpoint) and a workflow stage's sources (``jamflow workflow digest``, the
files of stage_sources). Standard library only: jamflow/__init__.py uses it before numba loads.
"""
from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
"""The folder of the jamflow package this module belongs to (``src/jamflow`` in a checkout)."""


def source_digest(files, root=PACKAGE) -> str:
    """sha256 (64 hex digits) of source files: for each, in the order of its path's parts
    relative to ``root``, that relative path (POSIX), a NUL byte and the file's bytes. The
    same files under another root give the same digest; a renamed, added, removed or edited
    file gives another. ValueError for a file outside ``root``."""
    root = Path(root)
    digest = hashlib.sha256()
    for rel in sorted(Path(path).relative_to(root) for path in files):
        digest.update(rel.as_posix().encode() + b"\0" + (root / rel).read_bytes())
    return digest.hexdigest()


def package_sources(subpackages=None, root=PACKAGE) -> list[Path]:
    """The ``.py`` files of the package at ``root`` (``__pycache__`` left out), or of the
    given subpackages only (e.g. ("core", "engine")), sorted."""
    root = Path(root)
    files = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.relative_to(root).parts)
    if subpackages is not None:
        files = [p for p in files if p.relative_to(root).parts[0] in subpackages]
    return files


def _module_file(module: str, src_dir: Path) -> str | None:
    """Path (relative to src_dir, the package folder) of the module ``jamflow.a.b``:
    ``a/b.py`` or ``a/b/__init__.py``; None when it is not a module of the package."""
    parts = module.split(".")[1:]
    for rel in ("/".join(parts) + ".py", "/".join(parts + ["__init__.py"])):
        if rel and (src_dir / rel).is_file():
            return rel
    return None


def _module_name(rel: str) -> str:
    """``a/b.py`` or ``a/b/__init__.py`` -> ``jamflow.a.b``."""
    parts = rel[:-3].split("/")
    return ".".join(["jamflow"] + (parts[:-1] if parts[-1] == "__init__" else parts))


@functools.lru_cache(maxsize=None)  # the workflow asks for every stage's closure: parse each file once
def package_imports(rel: str, src_dir: Path) -> frozenset[str]:
    """Paths of the package modules that the module at ``rel`` imports anywhere in it
    (absolute or relative, ``from pkg import module`` included), with the ``__init__.py``
    of every package on the way."""
    name = _module_name(rel)
    package = name if rel.endswith("__init__.py") else name.rpartition(".")[0]
    modules = set()
    for node in ast.walk(ast.parse((src_dir / rel).read_text(), filename=rel)):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            if module.split(".")[0] != "jamflow":
                continue
            modules.add(module)
            modules.update(f"{module}.{alias.name}" for alias in node.names)  # from pkg import module
        elif isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names if alias.name.split(".")[0] == "jamflow")
    found = set()
    for module in modules:
        parts = module.split(".")
        for k in range(1, len(parts) + 1):  # the packages on the way, then the module itself
            path = _module_file(".".join(parts[:k]), src_dir)
            if path:
                found.add(path)
    return frozenset(found)


def import_closure(names, src_dir) -> list[str]:
    """The package modules ``names`` (paths relative to src_dir, the package folder) and
    all they import, directly or not, with the package's ``__init__.py``; sorted paths of
    the files that exist."""
    src_dir = Path(src_dir)
    todo, seen = list(names) + ["__init__.py"], set()
    while todo:
        rel = todo.pop()
        if rel in seen or not (src_dir / rel).is_file():
            continue
        seen.add(rel)
        parents = ["/".join(rel.split("/")[:k] + ["__init__.py"]) for k in range(1, rel.count("/") + 1)]
        todo.extend((package_imports(rel, src_dir) | set(parents)) - seen)
    return sorted(seen)
