# Every target bootstraps its own virtual environment in .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test test-thorough bench figures data verify clean clean-cache

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@echo "compiling the built-in integrators into the cache (once, a few minutes) ..."
	$(PY) -c "from replication.engine.warm import warm; warm()"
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

data: $(STAMP)
	$(PY) -m replication data

# recompute a seeded sample of every recorded log and compare it with data/ (a few minutes)
verify: $(STAMP)
	$(PY) -m replication verify

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis

# the compiled integrators and guarantee audits (rebuilt on demand), in the folder the
# package names (REPLICATION_CACHE_DIR moves it); needs no .venv
clean-cache:
	@dir="$$($(PYTHON) replication/engine/cache.py)" || exit 1; \
	du -sh "$$dir" 2>/dev/null || true; echo "rm -rf $$dir"; rm -rf "$$dir"
