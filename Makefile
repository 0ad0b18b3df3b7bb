# Two entry points: `make reproduce` (default scene end to end) and `make test`.
# Both create .venv from environment.lock when it is missing or older than the lock, and compile
# the numba kernels into their cache once (jamflow workflow warm), so that no first run looks hung.
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.jamflow-installed
BIN    := $(VENV)/bin
SCENE  ?= default
CORES  ?= 2

.PHONY: reproduce test test-slurm venv clean-venv lock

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

lock:
	uv pip compile --python-version 3.11 --generate-hashes requirements.in -o environment.lock

clean-venv:
	rm -rf $(VENV)
