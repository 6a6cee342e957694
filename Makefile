# wavecomp: two set-up commands on a fresh machine, `make demo` and `make test`.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PKGS := wavecomp_common stewart_controller wave_sim hinf_filter wave_predictor wave_bringup
# The pip ROS wheels set none of these: every target exports them.
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_DISTRO := jazzy
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONUNBUFFERED := 1
DEMO_ARGS ?=
PYTEST_ARGS ?=

.PHONY: demo test test-fast lint venv colcon-check bench clean browser

$(VENV)/.installed: requirements.txt $(foreach p,$(PKGS),ros_ws/src/$(p)/setup.py)
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "python3 must be 3.11 (pybullet has cp311 wheels only); got " + sys.version' \
	  || { echo "set PYTHON=python3.11"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip==26.3
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps $(foreach p,$(PKGS),-e ros_ws/src/$(p))
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(BIN)/wavecomp run --duration 120 $(DEMO_ARGS)

test: venv lint colcon-check browser
	$(BIN)/python -m pytest --durations=15 $(PYTEST_ARGS)

# headless Chromium and its driver for tests/test_browser.py (Debian packages; root only). Where
# they cannot be installed the browser test skips, saying what is missing; make test goes on.
browser:
	@if [ -x /usr/bin/chromium ] && command -v chromedriver >/dev/null; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing chromium chromium-driver (apt-get) for the browser test"; \
	  (DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver >/dev/null 2>&1 \
	   || (apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver >/dev/null 2>&1)) \
	  || echo "could not install chromium: tests/test_browser.py will skip"; \
	else echo "chromium not installed and not root: tests/test_browser.py will skip"; fi

test-fast: venv
	$(BIN)/python -m pytest -m "not slow" $(PYTEST_ARGS)

# ruff pinned in requirements.txt, settings in ruff.toml: lint and format are both checked.
lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# colcon build of ros_ws against the pip ROS install (what a real ROS workspace does).
colcon-check: venv
	rm -rf /tmp/wavecomp_colcon && mkdir -p /tmp/wavecomp_colcon
	cd /tmp/wavecomp_colcon && $(abspath $(BIN))/colcon --log-base log build --base-paths $(abspath ros_ws/src) \
	  --build-base build --install-base install \
	  | tail -n 3
	test -f /tmp/wavecomp_colcon/install/wave_bringup/lib/wave_bringup/wavecomp
	test -f /tmp/wavecomp_colcon/install/wave_sim/share/wave_sim/package.xml
	test -f /tmp/wavecomp_colcon/install/wave_sim/lib/wave_sim/oracle_node
	grep -q 'oracle = wave_sim.oracle:ORACLE' /tmp/wavecomp_colcon/install/wave_sim/lib/python3.11/site-packages/wave_sim-*.egg-info/entry_points.txt

bench: venv
	$(BIN)/wavecomp bench

clean:
	rm -rf $(VENV) runs .pytest_cache
