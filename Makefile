# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: warm-up demo rmms test golden lint typecheck bench clean chromium notebooks docs

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# The install ends by compiling the numba kernels once (cached on disk), so that the
# first `ftp plan` after it does not wait for them: `make warm-up`.
$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	@$(MAKE) --no-print-directory warm-up
	touch $(STAMP)

# 4-step plans of the planar example (every kernel of the r = 1 and the sampled
# methods) and of a pose task (its rotation kernel); bench/first_run.py
# --after-install measures a first run after it.
WARM_UP_TASKS := tasks/planar3r_paredis.toml tasks/xarm7_pose.toml
warm-up:
	@echo "compiling the numba kernels once (cached for every later run) ..."
	@for task in $(WARM_UP_TASKS); do rm -rf $(VENV)/warm-up; \
	  $(BIN)/ftp plan $$task --steps 4 --no-figures --quiet --out $(VENV)/warm-up >/dev/null 2>&1; \
	  code=$$?; rm -rf $(VENV)/warm-up; \
	  [ $$code -eq 0 ] || [ $$code -eq 3 ] || [ $$code -eq 4 ] || \
	  { echo "the kernels' warm-up plan of $$task failed (exit $$code)"; exit 1; }; done

demo: $(STAMP)
	$(BIN)/ftp plan tasks/planar3r_paredis.toml --out out/planar3r_paredis
	$(BIN)/ftp verify out/planar3r_paredis

rmms: $(STAMP)
	$(BIN)/ftp plan tasks/rmms_circle.toml --out out/rmms
	$(BIN)/ftp verify out/rmms

lint: $(STAMP)
	$(BIN)/ruff check ftp tests bench docs
	$(BIN)/mypy

# One pytest worker per core (pytest-xdist), each kernel on its worker's thread:
# the suite's CPU time is ~9 min, so ~5 min on 2 cores instead of ~15 serial.
test: lint chromium
	FTP_THREADS=1 $(BIN)/python -m pytest -q -n auto --durations=15

# Every shipped task at its own settings, planned, certified and compared with
# its expected verdict, and the slow end-to-end cases (CI runs this too).
golden: $(STAMP)
	FTP_THREADS=1 $(BIN)/python -m pytest -q -n auto -rP -m "golden or slow" --durations=0

# Debian's chromium renders the viewer's saved page in a test; installed only
# when missing, and the test is skipped (saying why) when it cannot be.
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo -n ); \
	    $$SUDO apt-get install -y -q chromium >/dev/null 2>&1 || \
	    { $$SUDO apt-get update -q >/dev/null 2>&1 && $$SUDO apt-get install -y -q chromium >/dev/null 2>&1; } || \
	    echo "chromium could not be installed: the headless render test will be skipped"; }

# The documentation site (mkdocs.yml, docs/): the README's sections as pages, the
# task-file and CLI references generated from the parsers, the API reference from the
# docstrings; warnings are errors. Written to site/ (git-ignored).
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

notebooks: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,notebooks]"
	$(BIN)/jupyter lab notebooks/

# The speed issue's table (every shipped task against its target; ~10 min on the
# pure-Python planner), the scaling sweeps (~6 min, plot to out/bench/), then the
# two detailed single-task benchmarks. Medians; the machine may be shared.
bench: $(STAMP)
	mkdir -p out/bench
	$(BIN)/python bench/speed.py --json out/bench/speed.json
	$(BIN)/python bench/scaling.py --plot out/bench/scaling.png --json out/bench/scaling.json
	$(BIN)/python bench/plan_planar.py
	$(BIN)/python bench/plan_rmms.py --baseline
	$(BIN)/python bench/sweep_workers.py

clean:
	rm -rf out site .pytest_cache .mypy_cache .ruff_cache
