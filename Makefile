# prcg-minimal: the commands a newcomer runs. `make venv` is idempotent: it reinstalls only when
# requirements.txt or pyproject.toml change (the stamp file records the last install).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.installed-bench
# One BLAS thread a process, as one torch thread (prcg_minimal/__init__.py says why)
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1

.PHONY: venv demo test bench notebooks lab lint clean

venv: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -r requirements.txt
	$(BIN)/pip install -q --no-deps -e .
	touch $(STAMP)

$(BENCH_STAMP): $(STAMP) requirements-bench.txt
	$(BIN)/pip install -q -r requirements-bench.txt
	touch $(BENCH_STAMP)

demo: venv
	$(BIN)/python -m prcg_minimal demo --workers 2

test: venv
	$(BIN)/python -m pytest

bench: $(BENCH_STAMP)
	$(BIN)/python benchmarks/ppo_vs_sb3.py

notebooks: venv
	$(BIN)/python -m pytest tests/test_notebooks.py

# JupyterLab on the repository, opened at notebooks/: the notebooks' figures live in ../results/, which the server
# serves only below its root; every notebook names the kernel "python3", which ipykernel provides inside the venv
lab: venv
	$(BIN)/jupyter lab --notebook-dir=. --ServerApp.default_url=/lab/tree/notebooks

lint: venv
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) runs .pytest_cache
