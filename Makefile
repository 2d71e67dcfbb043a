# rotochute_sim: one-command set-up, tests, demo and benchmarks.
# DDS discovery stays on this machine (see README, "Why LOCALHOST").
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp
export PYTHONDONTWRITEBYTECODE := 1
export MPLBACKEND := Agg

VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed.stamp
# Python 3.12 (what Jazzy targets) where present, else python3 >= 3.10.
PYTHON ?= $(shell for p in python3.12 $$(ls -d $${PYENV_ROOT:-$$HOME/.pyenv}/versions/3.12*/bin/python3.12 2>/dev/null) python3; do \
	command -v $$p >/dev/null 2>&1 && $$p -c 'import sys; assert sys.version_info >= (3, 10)' 2>/dev/null && { echo $$p; break; }; done)

.PHONY: setup setup-browser lint test test-fast test-open demo bench reproduce docs clean

setup: $(STAMP)

$(STAMP): setup.py constraints.txt params/*.yaml
	@test -n "$(PYTHON)" || { echo "error: no python3 >= 3.10 found (3.12 preferred)"; exit 1; }
	@test -x $(BIN)/python || { echo "creating $(VENV) with $(PYTHON)"; $(PYTHON) -m venv $(VENV); }
	$(BIN)/python -m pip install -q --disable-pip-version-check -c constraints.txt \
		-e '.[ros,test]'
	@touch $@

# headless Chromium for the browser tests of the HTML reports (test/test_reports_browser.py):
# Debian's chromium package, installed where it is missing and we are root; else a note
setup-browser:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then \
		echo "setup-browser: $$(command -v chromium || command -v chromium-browser) present"; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else \
		echo "setup-browser: chromium missing and not root: the browser tests will be skipped (as root: make setup-browser)"; \
	fi

# ruff: the formatter's output and the rule set of ruff.toml, clean
lint: setup
	$(BIN)/ruff format --check --quiet .
	$(BIN)/ruff check --quiet .

# both cores (pytest-xdist); each worker takes its own ROS_DOMAIN_ID (test/conftest.py)
test: setup lint
	$(BIN)/python -m pytest -q -n 2 --dist worksteal --durations=12 test

test-fast: setup lint
	$(BIN)/python -m pytest -q -n 2 -m "not slow" test

# what the suite skips to keep its time: the library effects discovery does not yet find on every machine, as xfails
# (strict where no machine finds them), the searches on the other builds (params/worlds/second_build.yaml,
# third_build.yaml), effects hidden at half their typical size, the plan that breaks diagnose's tie on the
# vertical hops, and the flights that find what the short trials miss (high drops for the foam, the planned hop for
# the rotor drag)
test-open: setup
	ROTOCHUTE_TEST_OPEN=1 $(BIN)/python -m pytest -q -rxXf -n 2 test/test_discovery.py test/test_plan.py -k "each_hidden_effect or another_build or half_its_typical or breaks_a_tie or high_drops_compress or confounded_pair_finds"

demo: setup
	$(BIN)/rotochute demo --out demo_out

bench: setup
	$(BIN)/python bench/run_bench.py

# the API reference (pdoc) of `import rotochute_sim as rs` into docs/api/ (build output, not in git)
docs: setup
	$(BIN)/python docs/build_api.py docs/api

reproduce: setup
	$(BIN)/rotochute reproduce --report report/reproduce

clean:
	rm -rf $(VENV) build *.egg-info demo_out report docs/api
