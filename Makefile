# From a clean clone: `make demo` (a run, a bag, a report), `make test` (the tests; `make
# test-quick` the unit tests) and
# `make serve` (the suite, waiting for plans on contact_plan until Ctrl-C).
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
MSGS_STAMP := ros2_ws/install/.built-stamp
# DDS stays on the loopback (docs/ros2_from_pypi.md); every rclpy process inherits this.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONUNBUFFERED := 1
# One BLAS thread per process: the solvers are single-threaded and the machine has 2 cores.
export OPENBLAS_NUM_THREADS ?= 1
# Run a command inside the venv with the interface package sourced.
RUN := source $(VENV)/bin/activate && source ros2_ws/install/setup.sh &&
SCENARIO ?= flat_walk
# The demo ticks the LPG at 20 Hz of simulated time (each tick is a full re-solve).
DEMO_RATE ?= 100
# the closed loop in MuJoCo re-plans at 20 Hz (docs/simulation.md's results)
SIM_RATE ?= 20
QUICK ?=
# SIM=1: `make demo` simulates the robot in MuJoCo (closed loop).
SIM ?=

.PHONY: setup demo demo-sim demo-processes serve bag-info bag-plot test test-quick bench paper clean

setup: $(MSGS_STAMP)

$(STAMP): requirements.txt constraints.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet "pip==26.3"
	$(PY) -m pip install --quiet "setuptools==79.0.1" "wheel==0.45.1"
	$(PY) -m pip install --quiet -r requirements.txt -c constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

$(MSGS_STAMP): $(STAMP) $(shell find ros2_ws/src -type f 2>/dev/null)
	source $(VENV)/bin/activate && cd ros2_ws && \
	  export CMAKE_PREFIX_PATH=$$VIRTUAL_ENV AMENT_PREFIX_PATH=$$VIRTUAL_ENV && \
	  colcon build > ../$(VENV)/colcon.log 2>&1 || \
	  { tail -40 ../$(VENV)/colcon.log; exit 1; }
	touch $@

# Each demo ends with the bag's physics verifier (docs/ros_pipeline.md, "Verifying a bag"): the
# demo fails when a bound of config/check.yaml is broken.
DEMO_BAG := bags/$(SCENARIO)_$(shell date -u +%Y%m%dT%H%M%S)
demo: setup
	$(RUN) python -m centroidal_lpg.run --scenario $(SCENARIO) --rate $(if $(SIM),$(SIM_RATE),$(DEMO_RATE)) --compiled $(if $(SIM),--sim,) --bag $(DEMO_BAG) && \
	  python -m centroidal_lpg.bag check $(DEMO_BAG)

# The same run with TALOS simulated in MuJoCo, closed loop: `make demo-sim` or `make demo SIM=1`.
demo-sim: setup
	$(RUN) python -m centroidal_lpg.run --scenario $(SCENARIO) --rate $(SIM_RATE) --compiled --sim --bag $(DEMO_BAG) && \
	  python -m centroidal_lpg.bag check $(DEMO_BAG)

# The same run with one OS process per node (wall clock).
demo-processes: setup
	$(RUN) python -m centroidal_lpg.run --scenario $(SCENARIO) --processes

# The suite as a service: `make serve [ROBOT=talos] [RATE=100] [HORIZON=2.0] [CONTROL=wrench]
# [PARAMS=config/params/example.yaml] [BAG=bags/x] [PROCESSES=0] [SCENARIO=name] [SIM=1]
# [PLANNER=1] [LIVE_PORT=8765|0]`; PLANNER=1 adds the contact planner (terrain + goal in); prints "serve: ready for plans" and waits; Ctrl-C stops every node and
# closes the bag. RATE and HORIZON, when given, override a PARAMS file's values.
ROBOT ?= talos
CONTROL ?=
PROCESSES ?= 1
LIVE_PORT ?= 8765
SERVE_SCENARIO = $(if $(filter command line,$(origin SCENARIO)),$(SCENARIO),)
serve: setup
	$(RUN) python -m centroidal_lpg.serve --robot $(ROBOT) $(if $(RATE),--rate $(RATE),) \
	  $(if $(HORIZON),--horizon $(HORIZON),) $(if $(PARAMS),--params-file $(PARAMS),) \
	  $(if $(CONTROL),--control $(CONTROL),) $(if $(filter command line,$(origin BAG)),--bag $(BAG),) \
	  $(if $(filter 0,$(PROCESSES)),--single-process,) $(if $(SERVE_SCENARIO),--scenario $(SERVE_SCENARIO),) \
	  $(if $(SIM),--sim,) $(if $(PLANNER),--planner,) --live-port $(LIVE_PORT) --compiled

# Inspect a bag (default: the newest under bags/): `make bag-info BAG=bags/<run>`.
BAG ?= $(shell ls -td bags/*/ 2>/dev/null | head -1)
bag-info: setup
	$(RUN) python -m centroidal_lpg.bag info $(BAG)

bag-plot: setup
	$(RUN) python -m centroidal_lpg.bag plot $(BAG)

test: setup browser-deps
	$(RUN) python -m pytest -q -p no:cacheprovider tests

# The fast lane: the unit tests only (no ROS graph, nothing marked slow; tests/conftest.py marks them).
test-quick: setup
	$(RUN) python -m pytest -q -p no:cacheprovider -m unit tests

bench: setup
	$(RUN) for b in tests/benchmarks/bench_*.py; do echo "== $$b"; python $$b || exit 1; done

# Debian's Chromium for the browser test and the PNG frames (only as root, only if missing).
.PHONY: browser-deps
browser-deps:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || echo "browser-deps: chromium could not be installed (needs root and apt): the browser test will skip"; }

# The paper's experiments (docs/experiments.md): Table I, Table II (debris; resumes from its
# records), Fig. 2/3/5/6 (proxy), 8 (CWC), 9, 10, 11 and README.md into tests/benchmarks/results/paper/.
# `make paper QUICK=1`: 5 debris per set, fewer samples, into tests/benchmarks/results/paper/quick/.
PAPER_OUT := tests/benchmarks/results/paper$(if $(QUICK),/quick,)
paper: setup
	mkdir -p $(PAPER_OUT)
	$(RUN) python -m proxy_learning figures --out $(PAPER_OUT) $(if $(QUICK),--joint-samples 200,)
	$(RUN) python -m centroidal_lpg.cwc.figure --out $(PAPER_OUT)/fig8_cwc.png $(if $(QUICK),--boundary-samples 50 --volume-samples 200,)
	$(RUN) python -m centroidal_lpg.experiments paper $(if $(QUICK),--quick,)

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
