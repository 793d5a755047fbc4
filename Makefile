# Every target brings the workspace up to date first (tools/bootstrap.sh is a
# no-op when nothing changed), then runs inside the ROS environment.
SHELL := /bin/bash

BOOTSTRAP := tools/bootstrap.sh
ROS_ENV := tools/ros-env

# Test isolation: DDS traffic stays on this host, and each run gets its own
# domain unless the caller chose one (valid ids are 0-232). The tests claim it with
# a lock in $TMPDIR/iqv-ros-domains and move to a free id when another live run
# holds it (iqv_metrics/nodeset/domains.py), so concurrent runs on one host never share one.
ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))
TEST_ENV := ROS_PYTHON_CHECK_FIELDS=1 ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

# The suite runs in parallel (pytest-xdist): one more worker than cores, since the node tests wait on
# their processes more than they compute. Each worker claims a DDS domain of its own (the lock above).
# TEST_WORKERS=0 runs it in one process.
TEST_WORKERS ?= $(shell echo $$(( $$(nproc) + 1 )))
PYTEST := python -m pytest tests -q -n $(TEST_WORKERS) --dist worksteal

# Lint and type gates (configuration: pyproject.toml), all failing the build:
# ruff check and ruff format on src, tests and tools; mypy on the four
# packages in one run and on each test directory (each has its own conftest).
SRC_PACKAGES := src/iqv_vessel_sim/iqv_vessel_sim src/iqv_trajectory/iqv_trajectory \
	src/iqv_controller/iqv_controller src/iqv_metrics/iqv_metrics
LINT_PATHS := src tests tools
MYPY_GROUPS := "$(SRC_PACKAGES)" "tests/*.py tests/unit tools/benchmark.py" tests/e2e tests/nodes tests/recording

.PHONY: all bootstrap demo lint test test-full bench clean

all: test

bootstrap:
	$(BOOTSTRAP)

demo: bootstrap
	$(ROS_ENV) iqv-experiment config/scenarios/kambara_cycloid_var.yaml --out out/demo --overwrite
	$(ROS_ENV) iqv-metrics out/demo/run.mcap --plot out/demo/plots

lint: bootstrap
	$(ROS_ENV) ruff check $(LINT_PATHS)
	$(ROS_ENV) ruff format --check $(LINT_PATHS)
	@for group in $(MYPY_GROUPS); do echo "mypy $$group"; $(ROS_ENV) mypy $$group || exit 1; done

# The default tier (CI): every test except those marked `full`.
test: lint
	$(TEST_ENV) $(ROS_ENV) $(PYTEST)

# Both tiers: adds the full-length scenario runs and the reproduction report. In one process: in
# parallel workers, 2 of 3 runs failed a node test that met another test's in-process node still
# on the worker's domain (a ghost the module-end garbage collection did not always clear).
test-full: lint
	$(TEST_ENV) $(ROS_ENV) python -m pytest tests -q -m "full or not full"

bench: bootstrap
	$(ROS_ENV) python tools/benchmark.py

clean:
	rm -rf build install log out
