# Quick start: `make demo` runs the main job on the reference machine, `make test` the test suite.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): setup.cfg pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[all]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(PY) -m feeddrive.cli demo --out results/demo

# the suite on every core (one worker process per core; a test file stays on one worker, so
# that its module fixtures are built once; the files in the order of the collection, the longest
# first: tests/conftest.py)
test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

bench: $(STAMP)
	MPLBACKEND=Agg $(PY) bench/run_all.py

clean:
	rm -rf $(VENV) results .cache
