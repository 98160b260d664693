# hover_afsmc: two commands on a fresh machine (Debian, CPython 3.11, no ROS):
#   make demo   set up, then run the main job
#   make test   set up, then run every test
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
UV := $(VENV)/bin/uv
# Two stages: the package on the part of the pinned tree it runs on (make demo's), then the
# rest of the lock (the campaign tool's Dask and Parquet, the test and lint tools, colcon)
# and what only the tests use (the example controller, the ros2 clients, the Foxglove
# decoders).
BASE := $(VENV)/.hover-base
STAMP := $(VENV)/.hover-setup
OUT ?= runs/demo
# The real ros2 command line and launch (not on PyPI): installed from these tarballs where
# they exist, so that the client tests run; elsewhere those tests skip and say why.
ROS2_CLIENTS ?= $(abspath ../shared/tools/ros2-jazzy-clients/install.sh)
FOXGLOVE := test/foxglove
# The template of a controller of your own: installed (not editable, as a user's package
# is) so that the tests run it through every path; make test runs its tests too.
EXAMPLE := examples/hover_mine
EXAMPLE_FILES := $(EXAMPLE)/pyproject.toml $(wildcard $(EXAMPLE)/hover_mine/*.py)
# The ROS wheels do not set AMENT_PREFIX_PATH; message definitions live under the venv.
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1
export MPLBACKEND := Agg
PIP := $(PY) -m pip install --quiet --disable-pip-version-check

.PHONY: setup demo demo-offline test test-fast lint bench clean

setup: $(STAMP)

# uv installs a pinned tree (the same pins pip would take) with parallel downloads, and
# compiles the bytecode once, since the targets here run with PYTHONDONTWRITEBYTECODE; pip is
# the fallback where uv cannot reach the index (a mirror set in pip.conf, say).
INSTALL = $(UV) pip install --quiet --python $(PY) --compile-bytecode -r $(1) || \
	  { echo 'setup: uv failed (it reads no pip.conf); installing $(1) with pip'; \
	    $(PIP) --upgrade pip==26.3 && $(PIP) -r $(1); }

# make demo's stage: requirements/run.txt, the part of the lock the package runs on.
$(BASE): requirements/run.txt setup.py setup.cfg package.xml hover_afsmc/executables.py
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) uv==0.13.15
	$(call INSTALL,requirements/run.txt)
	$(UV) pip install --quiet --python $(PY) --no-deps --no-build-isolation -e . || \
	  $(PIP) --no-deps --no-build-isolation -e .
	@touch $(BASE)

$(STAMP): $(BASE) requirements/lock.txt $(FOXGLOVE)/package-lock.json $(EXAMPLE_FILES)
	$(call INSTALL,requirements/lock.txt)
	$(UV) pip install --quiet --python $(PY) pip==26.3 || $(PIP) --upgrade pip==26.3
	$(PIP) --no-deps --no-build-isolation --force-reinstall $(EXAMPLE)
	@if [ -f "$(ROS2_CLIENTS)" ]; then bash "$(ROS2_CLIENTS)" $(VENV); \
	  else echo "setup: no $(ROS2_CLIENTS): the ros2 client tests will skip"; fi
	@if command -v npm >/dev/null; then npm ci --silent --no-audit --no-fund --prefix $(FOXGLOVE); \
	  else echo "setup: no npm: the Foxglove decoder tests will skip"; fi
	@touch $(STAMP)
	@echo "setup: $(VENV) ready"

demo: $(BASE)
	$(PY) -m hover_afsmc.cli.paper_demo --out $(OUT)

demo-offline: $(BASE)
	$(PY) -m hover_afsmc.cli.paper_offline --out $(OUT)-offline

# Every test but the realtime loops' on every core (a file's tests on one worker, its
# fixtures made once), then the realtime ones alone: whether they keep up is the machine's.
TEST_JOBS ?= auto
test: setup
	@$(PY) -m pytest -q -p no:cacheprovider -n $(TEST_JOBS) --dist loadfile -m 'not realtime' \
	  test $(EXAMPLE)/tests; a=$$?; \
	$(PY) -m pytest -q -p no:cacheprovider -m realtime test $(EXAMPLE)/tests; b=$$?; \
	echo "test: the rest exited $$a, the realtime tests $$b"; exit $$(( a > b ? a : b ))

# The pure tier: no ROS graph, no real client, no subprocess or build (under a minute);
# test/conftest.py fails an unmarked test that starts a process or an rclpy context.
test-fast: setup
	$(PY) -m pytest -q -p no:cacheprovider -m 'not graph and not clients and not slow' test $(EXAMPLE)/tests

lint: setup
	$(PY) -m pytest -q -p no:cacheprovider test/test_lint.py

bench: setup
	cd bench && ../$(PY) report.py --out ../docs/performance.md

clean:
	rm -rf build install log runs .pytest_cache
