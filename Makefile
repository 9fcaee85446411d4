# ecgrasp: two commands on a fresh machine, `make demo` and `make test`; each does its own set-up.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SAMPLE := sample_data/experiment3.mcap

.PHONY: setup demo test lint format bench sample-data screenshots clean system-deps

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

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# torch is pinned (==2.13.0) in pyproject.toml: a looser pin would pull a multi-GB CUDA build.
	$(BIN)/python -m pip install -q -e ".[dev,ray]"
	@touch $(STAMP)

demo: setup
	$(BIN)/ecgrasp place $(SAMPLE) --overwrite

test: setup
	$(BIN)/ruff check ecgrasp cli tests bench
	$(BIN)/ruff format --check ecgrasp cli tests bench
	$(BIN)/python -m pytest -q

lint: setup
	$(BIN)/ruff check ecgrasp cli tests bench

format: setup
	$(BIN)/ruff format ecgrasp cli tests bench
	$(BIN)/ruff check --fix ecgrasp cli tests bench

bench: setup
	$(BIN)/python bench/run_all.py

# Viewer screenshots for docs/viz.md (needs chromium: apt-get install -y chromium).
screenshots: setup
	$(BIN)/python bench/viz_screenshots.py

sample-data: setup
	$(BIN)/ecgrasp simulate --layout experiment3 --frames 3 -o $(SAMPLE) --overwrite

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
