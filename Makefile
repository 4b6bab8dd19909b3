# Two commands for a fresh clone: `make test` and `make demo` (each sets up .venv first).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.pnac-installed
BENCH_STAMP := $(VENV)/.pnac-bench-installed
# SafeOpt (bench/bench_peer.py) needs numpy < 2: its own environment, bench/peer/.venv.
PEER_VENV := bench/peer/.venv
PEER_STAMP := $(PEER_VENV)/.pnac-peer-installed
OUT ?= runs/demo
EPISODES ?= 40

.PHONY: setup test demo bench bench-env peer-env stress docs clean

setup: $(STAMP)

$(STAMP): requirements.txt requirements-ray.txt requirements-docs.txt requirements-typing.txt \
  requirements-test.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements-test.txt
	$(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation -e .
	@# setup.cfg puts the executables where `ros2 run` looks (lib/pnac_ros); link them
	@# into .venv/bin too, so that an activated environment has them on PATH.
	for f in $(VENV)/lib/pnac_ros/*; do [ -e "$$f" ] || continue; \
	  ln -sf ../lib/pnac_ros/$$(basename $$f) $(VENV)/bin/; done
	touch $@

$(BENCH_STAMP): $(STAMP) requirements-bench.txt
	$(PY) -m pip install --disable-pip-version-check -q -r requirements-bench.txt
	touch $@

$(PEER_STAMP): bench/peer/requirements.txt
	test -x $(PEER_VENV)/bin/python || $(PYTHON) -m venv $(PEER_VENV)
	$(PEER_VENV)/bin/python -m pip install --disable-pip-version-check -q \
	  -r bench/peer/requirements.txt
	touch $@

# Both benchmark environments: .venv with cvxpy, bench/peer/.venv with SafeOpt.
bench-env: $(BENCH_STAMP) $(PEER_STAMP)
peer-env: $(PEER_STAMP)

# pytest exits 5 when it collects no test: that is reported and treated as a failure.
# The peer environment is needed by test/test_bench.py (the SafeOpt worker).
# PYTEST_WORKERS pytest processes (pytest-xdist), one test file at a time each (its
# module fixtures once); 0 runs the suite in this one process.
PYTEST_WORKERS ?= 2
test: setup peer-env
	@$(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadfile $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; \
	exit $$rc

# The ROS graph (simulator, controller, learner as three processes, lock-step) trains the
# uBot's PD gains with PNAC for 40 episodes: progress per episode, then summary.json and
# the figures in $(OUT) (a fresh runs/demo_N when it already holds a run); EPISODES=N for
# a shorter or longer run.
demo: setup
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
	$(VENV)/bin/pnac bringup --task ubot --algorithm pnac --episodes $(EPISODES) --out $(OUT)

# Every benchmark under bench/ (not the soak), one table of ratios, bench/results.json.
bench: bench-env
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
	$(PY) bench/run_all.py $(BENCH_ARGS)

# `make test` five times in a row, each on a fresh clone of HEAD, with both cores loaded
# by busy loops (bench/stress_ci.py; STRESS_ARGS='--runs 1' for a shorter session).
stress:
	$(PYTHON) bench/stress_ci.py $(STRESS_ARGS)

# The user guide into site/ (mkdocs --strict: a broken link or reference fails the build;
# the reference pages are generated from the code by docs/hooks/reference.py).
docs: setup
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) $(PEER_VENV) build install log *.egg-info
