PYTHON ?= python3
PIP ?= $(PYTHON) -m pip

.PHONY: install test test-slow bench lint compare clean

install:
	$(PIP) install -e ".[test]"

test:
	$(PYTHON) -m pytest -q -m "not slow"

test-slow:
	$(PYTHON) -m pytest -q -m slow

bench:
	$(PYTHON) benchmarks/run.py
	$(PYTHON) benchmarks/memory.py

# bit-identical results of every deck against a reference folder made by an older version:
#   python tools/compare_results.py produce /tmp/ref   (with the old code), then make compare REF=/tmp/ref
compare:
	@test -n "$(REF)" || (echo "usage: make compare REF=<folder from tools/compare_results.py produce>"; exit 2)
	rm -rf $(REF).new
	$(PYTHON) tools/compare_results.py produce $(REF).new
	$(PYTHON) tools/compare_results.py compare $(REF) $(REF).new

lint:
	$(PYTHON) -m ruff check gustloads tests benchmarks tools

clean:
	rm -rf build *.egg-info .pytest_cache
