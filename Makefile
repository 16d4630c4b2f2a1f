# robust_traj: `make demo` (main job), `make test` (test suite) and `make lint` (ruff,
# ruff.toml), all in .venv/.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Every ROS process started from here stays on this machine (DDS discovery on loopback).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv demo lint test test-slow test-all test-compat bench clean

IFACE := $(VENV)/.interfaces
IFACE_SRC := $(wildcard robust_traj_interfaces/*.txt robust_traj_interfaces/*.xml \
	robust_traj_interfaces/msg/*.msg robust_traj_interfaces/srv/*.srv)

$(STAMP): requirements.txt requirements-ros.txt setup.py setup.cfg package.xml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt -r requirements-ros.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

# robust_traj_interfaces, built with colcon into the venv (tools/build_interfaces.sh)
$(IFACE): $(STAMP) $(IFACE_SRC) tools/build_interfaces.sh
	tools/build_interfaces.sh $(VENV)
	touch $(IFACE)

venv: $(STAMP) $(IFACE)

demo: venv
	$(PY) -m robust_traj.apps.demo --out demo_output

LINT_PATHS := robust_traj test bench tools launch

lint: $(STAMP)
	$(PY) -m ruff check $(LINT_PATHS)

# two worker processes (pytest-xdist), a test module's tests on one of them (its
# module-scoped set-ups computed once)
PARALLEL := -n 2 --dist loadscope

test: venv
	$(PY) -m pytest -q $(PARALLEL)

test-slow: venv
	$(PY) -m pytest -q -m slow

test-all: venv
	$(PY) -m pytest -q -m "slow or not slow"

# The ROS-free tests on Ubuntu 24.04's apt versions of numpy, scipy, matplotlib and PyYAML
# (requirements-ubuntu2404.txt), in a venv of their own without ROS.
COMPAT_VENV := .venv-compat
COMPAT_STAMP := $(COMPAT_VENV)/.installed

$(COMPAT_STAMP): requirements-ubuntu2404.txt setup.py setup.cfg
	test -x $(COMPAT_VENV)/bin/python || python3 -m venv $(COMPAT_VENV)
	$(COMPAT_VENV)/bin/python -m pip install -q --disable-pip-version-check -r requirements-ubuntu2404.txt
	$(COMPAT_VENV)/bin/python -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $(COMPAT_STAMP)

test-compat: $(COMPAT_STAMP)
	$(COMPAT_VENV)/bin/python -m pytest -q $(PARALLEL) -m "not slow and not ros"

bench: venv
	$(PY) bench/planner.py
	$(PY) bench/service.py
	$(PY) bench/point_spacing.py

clean:
	rm -rf $(VENV) $(COMPAT_VENV) build install log demo_output
