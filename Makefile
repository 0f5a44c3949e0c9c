# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo rmms test lint typecheck bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ftp plan tasks/planar3r_paredis.toml --out out/planar3r_paredis
	$(BIN)/ftp verify out/planar3r_paredis

rmms: $(STAMP)
	$(BIN)/ftp plan tasks/rmms_circle.toml --out out/rmms
	$(BIN)/ftp verify out/rmms

lint: $(STAMP)
	$(BIN)/ruff check ftp tests bench
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/plan_planar.py
	$(BIN)/python bench/plan_rmms.py --baseline

clean:
	rm -rf out .pytest_cache .mypy_cache .ruff_cache
