PYTHON ?= python3
PIP ?= $(PYTHON) -m pip

.PHONY: install install-build test test-slow test-all bench lint compare clean dc3

install:
	$(PIP) install -e ".[test]"

# The slow tier's extra dependency: panelaero (doublet lattice), for the tests that
# regenerate builtin:gta and build models with build-fe. Installed by name from PyPI.
install-build:
	@echo "test-slow/test-all need .[test,build] (panelaero==2025.8): installing it first"
	$(PIP) install -e ".[test,build]"

# Fast tier: every reference check has a representative here (README, "Set up and test").
# Two pytest-xdist workers, one per core; --dist loadfile keeps each test file in one worker
# (module fixtures run once, a module's closing tally sees all its cases). PYTEST_WORKERS=0
# runs it in one process.
PYTEST_WORKERS ?= 2
test:
	$(PYTHON) -m pytest -q -m "not slow" -n $(PYTEST_WORKERS) --dist loadfile

# Slow tier only: long regressions, fault runs with worker pools, panelaero.
test-slow: install-build
	$(PYTHON) -m pytest -q -m slow

# Both tiers in one pytest run.
test-all: install-build
	$(PYTHON) -m pytest -q

bench:
	$(PYTHON) benchmarks/issue19.py
	$(PYTHON) benchmarks/sweep_medians.py
	$(PYTHON) benchmarks/run.py
	$(PYTHON) benchmarks/memory.py --eas 463
	$(PYTHON) benchmarks/free_flying.py

# bit-identical results of every deck against a reference folder made by an older version:
#   python tools/compare_results.py produce /tmp/ref   (with the old code), then make compare REF=/tmp/ref
compare:
	@test -n "$(REF)" || (echo "usage: make compare REF=<folder from tools/compare_results.py produce>"; exit 2)
	rm -rf $(REF).new
	$(PYTHON) tools/compare_results.py produce $(REF).new
	$(PYTHON) tools/compare_results.py compare $(REF) $(REF).new

lint:
	$(PYTHON) -m ruff check gustloads tests benchmarks tools

# the Loads Kernel DC3 tutorial model built from its FE matrices and panel cards (15.8 MB,
# so not committed; about 3 min on 2 cores): decks/dc3_cs25.yaml runs on it
dc3: build/dc3.h5

build/dc3.h5: examples/dc3/dc3.yaml
	@$(PYTHON) -c "import panelaero" 2>/dev/null || $(MAKE) install-build
	$(PYTHON) -m gustloads.cli model build-fe examples/dc3/dc3.yaml -o build/dc3.h5 --overwrite

clean:
	rm -rf build *.egg-info .pytest_cache
