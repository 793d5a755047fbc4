# Every target brings the workspace up to date first (tools/bootstrap.sh is a
# no-op when nothing changed), then runs inside the ROS environment.
SHELL := /bin/bash

BOOTSTRAP := tools/bootstrap.sh
ROS_ENV := tools/ros-env

# Test isolation: DDS traffic stays on this host, and each run gets its own
# domain unless the caller chose one (valid ids are 0-232). The tests claim it with
# a lock in $TMPDIR/iqv-ros-domains and move to a free id when another live run
# holds it (tests/domain_pool.py), so concurrent runs on one host never share one.
ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))
TEST_ENV := ROS_PYTHON_CHECK_FIELDS=1 ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

# Lint and type gates (configuration: pyproject.toml). LINT_PATHS are held
# clean and fail the build; FORMAT_CLEAN are the files already in ruff's
# format. SRC_CLEAN are the parts of src/ already clean on all three gates (one
# mypy group); the rest of src/ is reported by lint-src, not gated.
SRC_CLEAN := src/iqv_metrics/iqv_metrics/bag \
	src/iqv_metrics/iqv_metrics/evaluation/plots.py src/iqv_metrics/iqv_metrics/evaluation/energy.py \
	src/iqv_metrics/iqv_metrics/evaluation/series.py \
	src/iqv_metrics/iqv_metrics/experiments/reproduce.py src/iqv_metrics/iqv_metrics/experiments/comparison.py \
	src/iqv_metrics/iqv_metrics/experiments/paper_tables.py src/iqv_metrics/iqv_metrics/experiments/offline_cli.py \
	src/iqv_trajectory/iqv_trajectory/trajectories.py src/iqv_trajectory/iqv_trajectory/waypoints.py \
	src/iqv_trajectory/iqv_trajectory/reference.py src/iqv_trajectory/iqv_trajectory/path.py \
	src/iqv_vessel_sim/iqv_vessel_sim/frames.py src/iqv_vessel_sim/iqv_vessel_sim/validation.py \
	src/iqv_vessel_sim/iqv_vessel_sim/config_paths.py src/iqv_vessel_sim/iqv_vessel_sim/current.py \
	src/iqv_vessel_sim/iqv_vessel_sim/quasi_velocity.py src/iqv_vessel_sim/iqv_vessel_sim/schema.py
LINT_PATHS := tests tools $(SRC_CLEAN)
MYPY_GROUPS := "tests/*.py tools/benchmark.py" tests/e2e tests/nodes tests/recording "$(SRC_CLEAN)"
FORMAT_CLEAN := tests/suite_rules.py tests/test_suite_rules.py tests/e2e/test_realtime.py \
	tests/e2e/test_lockstep_paper.py tests/e2e/test_lockstep_cl.py $(SRC_CLEAN)

.PHONY: all bootstrap demo lint lint-src test test-full bench clean

all: test

bootstrap:
	$(BOOTSTRAP)

demo: bootstrap
	$(ROS_ENV) iqv-experiment config/scenarios/kambara_cycloid_var.yaml --out out/demo --overwrite
	$(ROS_ENV) iqv-metrics out/demo/run.mcap --plot out/demo/plots

lint: bootstrap
	$(ROS_ENV) ruff check $(LINT_PATHS)
	$(ROS_ENV) ruff format --check $(FORMAT_CLEAN)
	@# one mypy run per test directory (each has its own conftest module) and one for SRC_CLEAN
	@for group in $(MYPY_GROUPS); do echo "mypy $$group"; $(ROS_ENV) mypy $$group || exit 1; done
	@$(MAKE) --no-print-directory lint-src

# Report only (never fails): what src/ still has to fix.
lint-src:
	@echo "lint-src (report only):"
	@$(ROS_ENV) ruff check --statistics src || true
	@$(ROS_ENV) mypy src/iqv_vessel_sim/iqv_vessel_sim src/iqv_trajectory/iqv_trajectory \
		src/iqv_controller/iqv_controller src/iqv_metrics/iqv_metrics | tail -n 1 || true

# The default tier (CI): every test except those marked `full`.
test: lint
	$(TEST_ENV) $(ROS_ENV) python -m pytest tests -q

# Both tiers: adds the full-length scenario runs and the reproduction report.
test-full: lint
	$(TEST_ENV) $(ROS_ENV) python -m pytest tests -q -m "full or not full"

bench: bootstrap
	$(ROS_ENV) python tools/benchmark.py

clean:
	rm -rf build install log out
