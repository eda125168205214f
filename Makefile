# Two commands on a fresh machine (Python 3.11): `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
# torch is pinned: an unpinned torch pulls a CUDA build of several GB.
TORCH ?= torch==2.13.0
ROS := ros-jazzy-rclpy ros-jazzy-common-interfaces ros-jazzy-rmw-fastrtps-cpp

.PHONY: install demo test test-stress clean

$(VENV)/.installed: setup.py
	python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q $(TORCH)
	$(PIP) install -q $(ROS)
	$(PIP) install -q -e '.[test,synth]'
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/circlat demo
	$(VENV)/bin/circlat demo --bag bags/scenes_rgbd

test: install
	$(PY) -m pytest -q --timeout=300 test

# the DDS tests with both cores kept busy and stale Fast DDS files present (RUNS=3 by default)
test-stress: install
	PY=$(PY) scripts/stress.sh

clean:
	rm -rf $(VENV) runs build install log
