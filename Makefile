# Quick start on a fresh machine with only Python 3.11: `make bench`, `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint bench bench-long perf perf-quick clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: $(STAMP)
	mkdir -p out
	$(BIN)/rowpilot bench --scenario seed --json out/bench-seed.json --plot out/bench-seed.png

bench-long: $(STAMP)
	$(BIN)/python -m pytest -m slow tests/test_bench_scenarios.py

# The performance suite (issue 7): every figure vs its anchor, 5 runs, about 15 minutes.
perf: $(STAMP)
	mkdir -p out
	$(BIN)/rowpilot perf --json out/perf.json --write-docs docs/PERFORMANCE.md

perf-quick: $(STAMP)
	$(BIN)/rowpilot perf --quick

clean:
	rm -rf $(VENV) out build *.egg-info
