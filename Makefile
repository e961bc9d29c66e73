# One-command set-up: `make demo` runs the default lecture scenario, `make test` runs the tests.
# Both create the virtual environment .venv on first use (Python >= 3.11 as python3).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
ARGS ?=

.PHONY: demo run test lint bench clean browser notebooks

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

demo: $(BIN)/.installed
	$(BIN)/wmrsim run
	@echo "next: .venv/bin/wmrsim --help, make run ARGS='circle --method rk4', or"
	@echo "      'source .venv/bin/activate' once, then wmrsim run circle, wmrsim scenarios, ..."

# any run: make run ARGS="circle --method rk4 --dt 0.01"
run: $(BIN)/.installed
	$(BIN)/wmrsim run $(ARGS)

# The report page is tested in a real headless browser (Debian's chromium package). Without a
# browser, and without root and apt-get to install one, its tests are skipped with the reason
# (.ci/run sets WMRSIM_REQUIRE_BROWSER=1, which makes a missing browser a failure).
browser:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 \
	    || command -v google-chrome >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  (apt-get -o DPkg::Lock::Timeout=300 update -qq && DEBIAN_FRONTEND=noninteractive \
	   apt-get -o DPkg::Lock::Timeout=300 install -y -qq chromium) \
	  || echo "could not install chromium: the report page's browser tests will be skipped"; \
	else \
	  echo "no chromium, and no root apt-get to install it: the report page's browser tests" \
	       "will be skipped (install chromium to run them)"; \
	fi

test: $(BIN)/.installed browser
	$(BIN)/python -m pytest

# The course notebooks (notebooks/) in JupyterLab; installs it into .venv on first use.
notebooks: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e ".[notebooks]"
	$(BIN)/jupyter lab notebooks

lint: $(BIN)/.installed
	$(BIN)/ruff check src tests benchmarks

bench: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e ".[dev,bench]"
	$(BIN)/python benchmarks/bench_core.py
	$(BIN)/python benchmarks/bench_performance.py
	$(BIN)/python benchmarks/readme_table.py
	$(BIN)/python benchmarks/bench_cli.py
	$(BIN)/python benchmarks/bench_drivetrain.py

clean:
	rm -rf $(VENV) wmrsim-out .pytest_cache
