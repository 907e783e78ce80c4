# redundant_snake: set-up, tests, the main job.  Everything runs from the project's own venv.
#   make test   - create .venv (Python 3.11, pinned deps), install the package, run the test suite
#   make demo   - create .venv if needed and run the main job: the paper's experiment (case 2)
#                 as a node graph on the simulated robot (run folder under runs/)
#   make paper  - the paper's offline simulations (cases 1-4), CSV and figures in out/paper
#   make bench  - print the benchmark figures (name: value unit)
#   make mutation - mutation testing of the safety/data modules (slow; docs/mutation.md)
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python

# ROS 2 from PyPI wheels: the venv is the ament prefix, and discovery never leaves loopback.
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
# Large shared-memory segments for images, UDP on loopback only (see the file).
export FASTRTPS_DEFAULT_PROFILES_FILE := $(abspath config/fastdds_profile.xml)
export MPLBACKEND := Agg
# Small matrices: threaded BLAS only adds overhead and contention on 2 cores.
export OPENBLAS_NUM_THREADS := 1

.PHONY: setup test demo paper bench mutation clean

$(VENV)/.installed: requirements.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -r requirements.txt
	$(VENV)/bin/pip install --quiet --no-deps --no-build-isolation -e .
	@# setup.cfg puts executables where `ros2 run` finds them (<prefix>/lib/redundant_snake);
	@# link them onto the venv's PATH too.
	ln -sf $(abspath $(VENV))/lib/redundant_snake/* $(VENV)/bin/
	touch $@

setup: $(VENV)/.installed

test: setup
	$(PY) -m pytest test

demo: setup
	$(VENV)/bin/snake experiment $(DEMO_ARGS)

paper: setup
	$(VENV)/bin/snake paper --case all --out out/paper

bench: setup
	@for script in bench/bench_*.py; do $(PY) $$script || exit 1; done

# Mutation testing: mutmut (requirements-mutation.txt, installed here only) mutates the functions
# of mutation/scope.txt whose names contain MUTATION_ONLY (e.g. MUTATION_ONLY=snake_driver), runs
# at most MUTATION_TIMEOUT seconds on MUTATION_JOBS children, then prints the score per module.
MUTATION_ONLY    ?= .
MUTATION_TIMEOUT ?= 5400
MUTATION_JOBS    ?= 2

$(VENV)/.mutation-installed: requirements-mutation.txt $(VENV)/.installed
	$(VENV)/bin/pip install --quiet -r requirements-mutation.txt
	touch $@

mutation: setup $(VENV)/.mutation-installed
	mkdir -p mutants
	-nice -n 19 timeout -s INT $(MUTATION_TIMEOUT) $(VENV)/bin/mutmut run \
	    --max-children $(MUTATION_JOBS) \
	    $$(grep -v '^#' mutation/scope.txt | grep -e '$(MUTATION_ONLY)') > mutants/run.log 2>&1
	@tail -c 300 mutants/run.log | tr '\r' '\n' | tail -n 3
	$(PY) mutation/score.py

clean:
	rm -rf $(VENV) build install log out runs mutants *.egg-info
