# travmap: `make run` runs the default simulated mission, `make test` the test suite.
# Both create .venv on first use and install everything; the second time they are quick.

PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.travmap-installed
CONFIG ?= configs/default.yaml
# open3d cannot be imported without these Debian packages.
OS_PACKAGES := libusb-1.0-0 libgl1 libegl1 libx11-6 libudev1 libidn2-0

.PHONY: install run test test-fast lint bench os-packages docs model paper clean

install: os-packages $(STAMP)

os-packages:
	@sh tools/ensure_os_packages.sh $(OS_PACKAGES)

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "travmap needs Python >= 3.11, found " + sys.version.split()[0])'
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

run: install
	$(BIN)/travmap run $(CONFIG)

# The suite on every core (pytest-xdist, one test file (or mission) per worker at a time); PYTEST_WORKERS=0 runs it in one process.
# It prints its 15 slowest tests: the suite must stay under 15 minutes on 2 cores.
PYTEST_WORKERS ?= auto

test: install
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup --durations=15

test-fast: install
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup -m "not slow"

lint: install
	$(BIN)/ruff check .

bench: install
	@for b in tools/bench*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

docs: install
	$(BIN)/travmap config reference > docs/config-reference.md

# The shipped dataset and default model, from the seeded dataset section of the config
# (about 7 min for the dataset on 2 cores, 2 min for training).
model: install
	$(BIN)/travmap dataset $(CONFIG) --out data/datasets/paper.parquet
	$(BIN)/travmap train $(CONFIG) --data data/datasets/paper.parquet --out data/models/default.skops

# The paper's learning experiment on the shipped dataset (add DATA= to simulate a new one).
paper: install
	$(BIN)/python tools/reproduce_paper.py --config $(CONFIG) --data data/datasets/paper.parquet --out runs/paper

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
