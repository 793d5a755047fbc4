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
# format. SRC_CLEAN are the parts of src/ clean on all three gates (one mypy
# group); the rest of src/ (controller_node, runtime, trajectory_node, ros/
# conversions and node_support, sim_node) is reported by lint-src, not gated.
# The packages' setup.py files are gated by ruff only (four modules named setup).
SRC_CLEAN := src/iqv_metrics/iqv_metrics \
	$(addprefix src/iqv_vessel_sim/iqv_vessel_sim/, __init__.py config_paths.py current.py frames.py model.py \
		quasi_velocity.py scalar.py schema.py thrusters.py validation.py ros/__init__.py \
		sim/__init__.py sim/commander.py sim/disturbances.py sim/integrators.py sim/plant.py) \
	$(addprefix src/iqv_trajectory/iqv_trajectory/, __init__.py path.py reference.py trajectories.py waypoints.py) \
	$(addprefix src/iqv_controller/iqv_controller/, __init__.py cl.py errors.py factory.py iqv.py thrust_allocator_node.py)
SRC_SETUP := $(wildcard src/*/setup.py)
LINT_PATHS := tests tools $(SRC_CLEAN) $(SRC_SETUP)
MYPY_GROUPS := "tests/*.py tools/benchmark.py" tests/e2e tests/nodes tests/recording "$(SRC_CLEAN)"
FORMAT_CLEAN := tests/suite_rules.py tests/test_suite_rules.py tests/e2e/test_realtime.py \
	tests/e2e/test_lockstep_paper.py tests/e2e/test_lockstep_cl.py $(SRC_CLEAN) $(SRC_SETUP)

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
