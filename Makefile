# shoulder-sym: every target creates .venv on demand, so a fresh clone needs nothing else.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The C extension is rebuilt whenever a C source it is built from changes.
C_SOURCES := $(wildcard src/c/*.c src/c/*.h generated/shoulder_gen.*) src/shoulder_sym/_ckin.c setup.py
EXT_STAMP := $(VENV)/.extension

.PHONY: all venv demo test pytest ctest check-generated regenerate lint bench bench-quick clean

all: test

# setuptools >= 77 and wheel in the venv itself: `make regenerate` rebuilds the extension
# without build isolation (fast, offline), which needs them there.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 'setuptools>=77' wheel
	$(PY) -m pip install --quiet --no-build-isolation -e '.[dev]'
	touch $@ $(EXT_STAMP)

$(EXT_STAMP): $(STAMP) $(C_SOURCES)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

venv: $(EXT_STAMP)

demo: $(EXT_STAMP)
	$(PY) -m shoulder_sym study --plot results/

# pytest includes tests/test_generated_current.py (generated/ is current); two workers.
test: ctest pytest

pytest: $(EXT_STAMP)
	$(PY) -m pytest -q -n 2

# The C API on its own: strict C99 compile, -lm only, round trip and bad-input cases.
ctest:
	$(MAKE) -C tests/c run

# Regenerate into a temporary folder under another PYTHONHASHSEED than `make regenerate`
# uses and fail, with a unified diff, on any difference from generated/ (also in `make test`).
check-generated: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider tests/test_generated_current.py

# Regenerate, then rebuild the C extension (shoulder_sym._ckin) from the new generated C.
regenerate: $(STAMP)
	PYTHONHASHSEED=0 $(PY) -m derivation.generate generated
	$(MAKE) $(EXT_STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check src derivation tests benchmarks

bench: $(EXT_STAMP)
	$(PY) benchmarks/run.py

bench-quick: $(EXT_STAMP)
	$(PY) benchmarks/run.py --quick

clean:
	rm -rf build dist *.egg-info src/*.egg-info .pytest_cache results
	$(MAKE) -C tests/c clean
