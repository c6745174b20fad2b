# shoulder-sym: every target creates .venv on demand, so a fresh clone needs nothing else.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: all demo test pytest ctest check-generated regenerate lint bench bench-quick clean

all: test

$(STAMP): pyproject.toml setup.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

venv: $(STAMP)

demo: $(STAMP)
	$(PY) -m shoulder_sym study --plot results/

test: pytest ctest check-generated

pytest: $(STAMP)
	$(PY) -m pytest -q

# The generated C on its own: strict C99 compile, -lm only, round trip and bad-input cases.
ctest:
	$(MAKE) -C tests/c run

# Regenerate into a temporary folder and fail on any difference from generated/.
check-generated: $(STAMP)
	@tmp=$$(mktemp -d) && \
	$(PY) -m derivation.generate $$tmp 2>/dev/null && \
	if diff -ru --exclude=__pycache__ --exclude='*.so' generated $$tmp; then \
	  echo "check-generated: generated/ is current"; rm -rf $$tmp; \
	else echo "check-generated: generated/ is stale; run 'make regenerate'"; rm -rf $$tmp; exit 1; fi

# Regenerate, then rebuild the C extension (shoulder_sym._ckin) from the new generated C.
regenerate: $(STAMP)
	$(PY) -m derivation.generate generated
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .

lint: $(STAMP)
	$(VENV)/bin/ruff check src derivation tests benchmarks

bench: $(STAMP)
	$(PY) benchmarks/run.py

bench-quick: $(STAMP)
	$(PY) benchmarks/run.py --quick

clean:
	rm -rf build dist *.egg-info src/*.egg-info .pytest_cache results
	$(MAKE) -C tests/c clean
