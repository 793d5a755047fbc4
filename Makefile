# Every target brings the workspace up to date first (tools/bootstrap.sh is a
# no-op when nothing changed), then runs inside the ROS environment.
SHELL := /bin/bash

BOOTSTRAP := tools/bootstrap.sh
ROS_ENV := tools/ros-env

# Test isolation: DDS traffic stays on this host, and each run gets its own
# domain unless the caller chose one (valid ids are 0-232).
ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))
TEST_ENV := ROS_PYTHON_CHECK_FIELDS=1 ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

.PHONY: all bootstrap demo test bench clean

all: test

bootstrap:
	$(BOOTSTRAP)

demo: bootstrap
	$(ROS_ENV) iqv-experiment config/scenarios/kambara_cycloid_var.yaml --out out/demo --overwrite
	$(ROS_ENV) iqv-metrics out/demo/run.mcap --plot out/demo/plots

test: bootstrap
	$(TEST_ENV) $(ROS_ENV) python -m pytest tests -q

bench: bootstrap
	$(ROS_ENV) python tools/benchmark.py

clean:
	rm -rf build install log out
