"""The one source digest (jamflow.core.sources): what it covers and what changes it."""
import hashlib
import shutil
from pathlib import Path

from jamflow.core.sources import PACKAGE, package_sources, source_digest


def _tree(root: Path) -> Path:
    package = root / "jamflow"
    for rel, text in {"__init__.py": "", "core/a.py": "A = 1\n", "engine/b.py": "B = 2\n"}.items():
        (package / rel).parent.mkdir(parents=True, exist_ok=True)
        (package / rel).write_text(text)
    return package


def test_the_digest_names_files_within_their_package(tmp_path):
    """The same sources under two checkouts give one digest, the workflow's stage digest
    (names from the package folder on, a NUL, the bytes, in path order)."""
    one, two = _tree(tmp_path / "one"), _tree(tmp_path / "two" / "src")
    digest = source_digest(package_sources(root=one), one)
    assert digest == source_digest(package_sources(root=two), two)
    expected = hashlib.sha256()
    for rel in ("__init__.py", "core/a.py", "engine/b.py"):
        expected.update(rel.encode() + b"\0" + (one / rel).read_bytes())
    assert digest == expected.hexdigest()


def test_an_edit_a_rename_or_a_new_file_changes_the_digest(tmp_path):
    package = _tree(tmp_path)
    before = source_digest(package_sources(root=package), package)
    digests = set()
    (package / "core" / "a.py").write_text("A = 3\n")
    digests.add(source_digest(package_sources(root=package), package))
    shutil.move(package / "core" / "a.py", package / "core" / "c.py")
    digests.add(source_digest(package_sources(root=package), package))
    (package / "engine" / "d.py").write_text("")
    digests.add(source_digest(package_sources(root=package), package))
    assert before not in digests and len(digests) == 3


def test_subpackages_and_caches():
    engine = package_sources(("engine",))
    assert engine and all(p.relative_to(PACKAGE).parts[0] == "engine" for p in engine)
    assert not any("__pycache__" in p.parts for p in package_sources())
    assert PACKAGE / "__init__.py" in package_sources()
