# ecgrasp: two commands on a fresh machine, `make demo` and `make test`; each does its own set-up.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SAMPLE := sample_data/experiment3.mcap
LOCK := requirements/lock.txt
EXTRAS := dev ray
TOOLS_VENV := .venv-tools
PIP_TOOLS := pip==26.3.1 pip-tools==7.7.0
SOURCES := ecgrasp cli tests bench requirements
comma := ,
space := $(empty) $(empty)

.PHONY: setup demo test test-latest lock lint format bench sample-data screenshots clean system-deps

setup: system-deps $(STAMP)

# open3d needs the system library libusb-1.0: install it when we are root, else say how.
system-deps:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing libusb-1.0-0 (needed by open3d)" >&2; \
	    (apt-get install -y -qq libusb-1.0-0 >/dev/null 2>&1 || \
	     (apt-get update -qq >/dev/null && apt-get install -y -qq libusb-1.0-0 >/dev/null)) ; \
	  else \
	    echo "open3d needs libusb-1.0: run 'sudo apt-get install -y libusb-1.0-0' and retry" >&2; \
	    exit 1; \
	  fi; \
	fi

# The virtualenv is made from the lock (exact versions, hash-checked), then the project itself is
# installed without resolving anything again; `pip check` confirms the set is consistent.
# torch==2.13.0+cpu is the CPU build (a looser pin would pull a multi-GB CUDA build).
$(STAMP): pyproject.toml $(LOCK) requirements/tools.in
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --require-hashes -r $(LOCK)
	$(BIN)/python requirements/check_lock.py
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	@touch $(STAMP)

# Refresh the lock from pyproject.toml's ranges (P=NAME upgrades that package only).
lock:
	@test -x $(TOOLS_VENV)/bin/pip-compile || \
	  ($(PYTHON) -m venv $(TOOLS_VENV) && $(TOOLS_VENV)/bin/python -m pip install -q $(PIP_TOOLS))
	CUSTOM_COMPILE_COMMAND="make lock" $(TOOLS_VENV)/bin/pip-compile --quiet --generate-hashes \
	  --allow-unsafe --strip-extras --no-emit-index-url --no-emit-find-links \
	  $(foreach e,$(EXTRAS),--extra $(e)) $(if $(P),--upgrade-package $(P),--upgrade) \
	  -o $(LOCK) pyproject.toml requirements/tools.in

# The suite in a throw-away virtualenv made from pyproject.toml's ranges alone (today's newest
# releases within them), to see drift before it bites; prints what differs from the lock.
test-latest: system-deps
	@set -e; tmp=$$(mktemp -d /tmp/ecgrasp-latest.XXXXXX); trap 'rm -rf "$$tmp"' EXIT; \
	$(PYTHON) -m venv "$$tmp/venv"; \
	"$$tmp/venv/bin/python" -m pip install -q --upgrade pip; \
	"$$tmp/venv/bin/python" -m pip install -q -e ".[$(subst $(space),$(comma),$(EXTRAS))]"; \
	"$$tmp/venv/bin/python" requirements/check_lock.py --drift; \
	"$$tmp/venv/bin/ruff" check $(SOURCES); \
	"$$tmp/venv/bin/ruff" format --check $(SOURCES); \
	"$$tmp/venv/bin/python" -m pytest -q

demo: setup
	$(BIN)/ecgrasp place $(SAMPLE) --overwrite

test: setup
	$(BIN)/python requirements/check_lock.py
	$(BIN)/ruff check $(SOURCES)
	$(BIN)/ruff format --check $(SOURCES)
	$(BIN)/python -m pytest -q

lint: setup
	$(BIN)/ruff check $(SOURCES)

format: setup
	$(BIN)/ruff format $(SOURCES)
	$(BIN)/ruff check --fix $(SOURCES)

bench: setup
	$(BIN)/python bench/run_all.py

# Viewer screenshots for docs/viz.md (needs chromium: apt-get install -y chromium).
screenshots: setup
	$(BIN)/python bench/viz_screenshots.py

sample-data: setup
	$(BIN)/ecgrasp simulate --layout experiment3 --frames 3 -o $(SAMPLE) --overwrite

clean:
	rm -rf $(VENV) $(TOOLS_VENV) .pytest_cache .ruff_cache
