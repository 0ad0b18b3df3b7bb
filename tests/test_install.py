"""`pip install .` outside the checkout: the installed package runs from another directory.

The checkout's package is installed (not editable) into a new venv in a temporary folder, whose third-party
packages are this interpreter's (a .pth line: the test installs no dependency from an index, and
the checkout's editable finder, which lives in a .pth file of that folder, is not run). Its own
`jamflow` script then runs from an unrelated working directory: --help, a tiny shear-jam (a cold
numba cache: the kernels compile, 15-18 s measured on the 2-core machine), inspect of its output,
and plan of a scene, which outside a checkout names where it looked and --root. About 20 s in all."""
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the new venv's jamflow script, an empty working directory outside the checkout)."""
    base = tmp_path_factory.mktemp("install")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    Path(site, "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    source = base / "source"  # what `pip install .` reads, copied: its build leaves the checkout alone
    shutil.copytree(ROOT / "src", source / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    shutil.copy2(ROOT / "pyproject.toml", source)
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--no-cache-dir", "."], check=True, timeout=300, capture_output=True,
                   cwd=source)
    work = base / "elsewhere"
    work.mkdir()
    return venv / "bin" / "jamflow", work


def _env() -> dict:
    """This environment without what would point the install back at the checkout or its cache."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "JAMFLOW_NUMBA_CACHE_DIR")}


def _run(installed, *args):
    script, work = installed
    return subprocess.run([str(script), *args], cwd=work, env=_env(), capture_output=True, text=True, timeout=300)


def test_the_installed_package_is_not_the_checkout(installed):
    script, work = installed
    proc = subprocess.run([script.with_name("python"), "-c", "import jamflow; print(jamflow.__file__)"], cwd=work,
                          env=_env(), capture_output=True, text=True, check=True)
    assert not Path(proc.stdout.strip()).is_relative_to(ROOT), proc.stdout


def test_help_and_a_tiny_shear_jam_from_another_directory(installed):
    help_ = _run(installed, "--help")
    assert help_.returncode == 0 and "shear-jam" in help_.stdout
    run = _run(installed, "shear-jam", "--dim", "2", "--n", "16", "--phi", "0.7", "--seed", "1", "--min-strain", "0",
               "--max-strain", "0.02", "--out", "x.h5")
    assert run.returncode == 0, run.stderr
    assert "x.h5: unjammed by strain 0.02" in run.stdout
    inspect = _run(installed, "inspect", "x.h5")
    assert inspect.returncode == 0 and "phi" in inspect.stdout, inspect.stderr


def test_plan_outside_a_checkout_names_where_it_looked(installed):
    proc = _run(installed, "plan", "--scene", "paper")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "no scene files in " in proc.stderr and "--root" in proc.stderr, proc.stderr
