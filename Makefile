# Two entry points: `make reproduce` (default scene end to end) and `make test`.
# Both create .venv from environment.lock when it is missing or older than the lock, and compile
# the numba kernels into their cache once (jamflow workflow warm), so that no first run looks hung.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.jamflow-installed
BIN    := $(VENV)/bin
SCENE  ?= default
CORES  ?= 2

.PHONY: reproduce test test-slurm venv clean-venv lock docs

venv: $(STAMP)

$(STAMP): environment.lock pyproject.toml
	@echo "[jamflow] creating $(VENV) from environment.lock"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade --require-hashes --no-deps -r environment.lock
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	@$(BIN)/jamflow workflow warm
	@touch $(STAMP)

reproduce: $(STAMP)
	$(BIN)/snakemake --cores $(CORES) --config scene=$(SCENE)
	$(BIN)/snakemake --cores 1 --config scene=$(SCENE) --report results/$(SCENE)/report.html

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks tools
	$(BIN)/snakemake --lint
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest

# opt-in, as root: a single-node SLURM on this machine, then the SLURM profile against it
test-slurm: $(STAMP)
	tools/slurm-local.sh start
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest --run-slurm tests/test_slurm.py

# API pages from the docstrings into build/api (open build/api/index.html): pdoc, the optional
# `docs` extra of pyproject.toml, installed into the venv here (it is not in environment.lock, so
# neither CI nor `make test` installs it). Every module of the subpackages is named: a package's
# __all__ lists its lazy exports, not its modules; pdoc's notes on those exports are silenced.
DOCS_REQUIRES = $(shell $(PYTHON) -c 'import shlex, tomllib; print(*map(shlex.quote, tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["docs"]))')
MODULES = $(shell cd src && find jamflow -mindepth 2 -name '*.py' ! -name '__init__.py' ! -path '*__pycache__*' | sed 's/\.py$$//; s|/|.|g' | sort)
docs: $(STAMP)
	$(BIN)/python -m pip install --quiet $(DOCS_REQUIRES)
	$(BIN)/python -W "ignore:Found '" -m pdoc -o build/api jamflow $(MODULES)

lock:
	uv pip compile --python-version 3.11 --generate-hashes requirements.in -o environment.lock

clean-venv:
	rm -rf $(VENV)
