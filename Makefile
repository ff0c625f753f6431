# The two commands of README.md. `make run` sets up and starts the dashboard;
# `make test` sets up and runs every test (`make test-fast`: all but the browser and Docker
# ones, for the inner loop). `make setup` ends with the one-time compile of the
# simulation kernels into numba's cache (python -m heli_core.warmup). `make mutants` and
# `make kernel-mutants` are the mutation tests of docs/TESTING.md (CPU-heavy, not part of
# `make test` or CI).
PYTHON ?= python3
EXTRAS ?= dev
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
WARM := $(VENV)/.warm
# axe-core (npm registry) for the dashboard's accessibility test, pinned in tests/frontend/axe
AXE := tests/frontend/axe/node_modules/axe-core/axe.min.js

# time box of one `make mutants` [s]; the next one resumes where it stopped
MUTANTS_SECONDS ?= 3600
MUTANTS_CHILDREN ?= 2

# the slowest tests each `make test` lists at its end (docs/TESTING.md, "Time budget")
DURATIONS ?= 25

.PHONY: install setup test-setup run test test-fast bench mutants kernel-mutants clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".$(if $(EXTRAS),[$(EXTRAS)])"
	touch $(STAMP)

# compile the kernels now, visibly, rather than silently at the first simulation
$(WARM): $(STAMP) $(wildcard heli_core/*.py heli_core/kernel/*.py)
	$(PY) -m heli_core.warmup
	touch $(WARM)

$(AXE): tests/frontend/axe/package.json tests/frontend/axe/package-lock.json
	cd tests/frontend/axe && npm ci --no-audit --no-fund
	touch $(AXE)

install: $(STAMP)

setup: $(WARM)

# the test tools beyond pip's: axe-core for the accessibility test (npm, not needed to run)
test-setup: setup $(AXE)

run: setup
	$(VENV)/bin/helitune serve

test: test-setup
	$(PY) -m pytest -q --durations=$(DURATIONS)

# the inner loop: every test but the browser (Chromium) and Docker ones; needs neither installed
test-fast: setup
	$(PY) -m pytest -q -m "not browser and not docker" --durations=10

bench: setup
	$(PY) bench/bench_kernel.py

mutants: setup
	CI=true timeout $(MUTANTS_SECONDS) $(VENV)/bin/mutmut run --max-children $(MUTANTS_CHILDREN) || [ $$? -eq 124 ]
	$(PY) tools/mutation_score.py --survivors

kernel-mutants: setup
	$(PY) tools/kernel_mutants.py

clean:
	rm -rf $(VENV) data results test-artifacts mutants
