# shoulder-sym: every target creates .venv on demand, so a fresh clone needs nothing else.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# `make demo` needs only the runtime and matplotlib: its own stamp, without the dev tools.
DEMO_STAMP := $(VENV)/.demo
# The C extension is rebuilt whenever a C source it is built from changes.
C_SOURCES := $(wildcard src/c/*.c src/c/*.h generated/shoulder_gen.*) src/shoulder_sym/_ckin.c setup.py
EXT_STAMP := $(VENV)/.extension

.PHONY: all venv demo test pytest ctest check-generated regenerate lint bench bench-quick clean

all: test

# setuptools >= 77 and wheel in the venv itself: `make regenerate` rebuilds the extension
# without build isolation (fast, offline), which needs them there.
# Both install rules build the extension (pip install -e) and touch $(EXT_STAMP); the
# development and test rules require it (SHOULDER_SYM_REQUIRE_C=1: a C compile error fails
# the build instead of leaving an old extension behind), `make demo` does not.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 'setuptools>=77' wheel
	SHOULDER_SYM_REQUIRE_C=1 $(PY) -m pip install --quiet --no-build-isolation -e '.[dev]'
	touch $@ $(DEMO_STAMP) $(EXT_STAMP)

$(DEMO_STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 'setuptools>=77' wheel
	$(PY) -m pip install --quiet --no-build-isolation -e '.[plot]'
	touch $@ $(EXT_STAMP)

# Rebuild the extension only if a C source is newer than $(EXT_STAMP): right after an
# install rule it is current, so a fresh clone builds it once per make, not twice.
define build_extension
	@if [ -f $(EXT_STAMP) ] && [ -z "$$(find $(C_SOURCES) -newer $(EXT_STAMP))" ]; then \
	    echo "C extension current"; \
	else \
	    echo "$(PY) -m pip install --quiet --no-deps --no-build-isolation -e ."; \
	    SHOULDER_SYM_REQUIRE_C=1 $(PY) -m pip install --quiet --no-deps --no-build-isolation -e . \
	        && touch $(EXT_STAMP); \
	fi
endef

$(EXT_STAMP): $(STAMP) $(C_SOURCES)
	$(build_extension)

venv: $(EXT_STAMP)

demo: $(DEMO_STAMP)
	$(build_extension)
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
