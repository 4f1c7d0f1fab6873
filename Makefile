# Two commands set everything up and run: `make run` and `make test`.
# The virtual environment is built from a Python >= 3.12 found on this machine.

VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# A Python >= 3.12: python3.13/python3.12 on PATH (only if it really runs; pyenv shims may not),
# else the newest $(pyenv root)/versions/3.1[2-9]*.
FIND_PYTHON = for c in python3.13 python3.12; do \
	  if $$c -c 'import sys; sys.exit(sys.version_info < (3, 12))' >/dev/null 2>&1; then command -v $$c; exit 0; fi; \
	done; \
	root=$$(pyenv root 2>/dev/null || echo $$HOME/.pyenv); \
	for p in $$(ls -d $$root/versions/3.1[2-9]* 2>/dev/null | sort -V -r); do \
	  if $$p/bin/python -c 'import sys; sys.exit(sys.version_info < (3, 12))' >/dev/null 2>&1; then echo $$p/bin/python; exit 0; fi; \
	done; exit 1

.PHONY: run test test-fast test-cuda venv clean bench

venv: $(STAMP)

$(PY):
	@py=$$($(FIND_PYTHON)) || { echo "error: tsunami-damage needs Python >= 3.12 (dolfinx wheel); none found on PATH (python3.13, python3.12) or in pyenv versions. Install one, e.g. 'pyenv install 3.12'." >&2; exit 2; }; \
	echo "Creating $(VENV) from $$py"; $$py -m venv $(VENV)

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,gpu]'
	@touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/tsunami run breakwater-fracture --threads 2 --out runs/breakwater-fracture

test: $(STAMP)
	$(PY) -m pytest -q
	@# CUDA kernels against the CPU backend, in their own process under the numba-cuda simulator
	NUMBA_ENABLE_CUDASIM=1 $(PY) -m pytest -q -m cuda tests/unit/gpu

bench: $(STAMP)
	$(PY) bench/sph_throughput.py

clean:
	rm -rf runs .pytest_cache
