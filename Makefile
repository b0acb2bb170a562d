# Every target bootstraps its own virtual environment in .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test test-thorough bench figures data verify cross-cpu docs clean clean-cache

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@echo "compiling the built-in integrators into the cache (once, a few minutes) ..."
	$(PY) -c "from replication.engine.warm import warm; warm()"
	@echo "... and every experiment's at its quick preset (data/quick/, git-ignored)"
	$(PY) -m replication data --quick --jobs 2
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -n auto

test-thorough: $(STAMP)
	HYPOTHESIS_PROFILE=thorough $(PY) -m pytest -n auto

bench: $(STAMP)
	$(PY) benchmarks/bench.py

figures: $(STAMP)
	$(PY) -m replication figures

# two experiments at once, the longest chain first: the cores one leaves idle (12 min 46 s
# for every log on 2 quiet cores, with --force)
data: $(STAMP)
	$(PY) -m replication data --jobs 2

# the HTML API reference in docs/api/ (git-ignored), from the docstrings; fails on a
# reference or link that does not resolve (docs/build.py)
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(PY) docs/build.py

# recompute a seeded sample of every recorded log and compare it with the committed data/
# (1 min 44 s on 2 cores, two experiments at once)
verify: $(STAMP)
	$(PY) -m replication verify --jobs 2

# every experiment's quick logs recomputed under emulated CPUs (Debian's qemu-user:
# Nehalem-v2, no AVX; Haswell-v4, AVX2 + FMA) and compared with the native ones, numba's
# code compiled natively for each first (tools/cross_cpu.py); installs qemu-user as root
# with apt-get, else skips in one line
cross-cpu: $(STAMP)
	$(PY) tools/cross_cpu.py --install

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis docs/api

# the compiled integrators and guarantee audits (rebuilt on demand), in the folder the
# package names (REPLICATION_CACHE_DIR moves it; empty means unset); needs no .venv.
# Removes only a folder the package marked as its cache and that holds nothing else
# (replication/engine/cache.py, clean): never the working folder, never a file
clean-cache:
	@$(PYTHON) replication/engine/cache.py --clean
