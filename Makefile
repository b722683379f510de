# Build, test and demo entry points of the wheeled snake suite.
# Only python3.11 is needed up front: every target that needs the venv creates .venv first.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := test

PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check
PKGS := snake_model snake_bag snake_msgs_py snake_node_kit snake_sim snake_controller snake_tools snake_gym snake_study snake_bringup

# Stamps: requirements installed; the ten packages installed from the current src/ tree.
REQ_STAMP := $(VENV)/.requirements-installed
INSTALL_STAMP := $(VENV)/.snake-installed

# Every source file and folder under src/ (a folder's time changes when a file is added or
# removed), without build artefacts that the install itself writes there.
SRC_DEPS := $(shell find src \( -path 'src/*/build' -o -name '*.egg-info' -o -name __pycache__ \
	-o -name '*.pyc' \) -prune -o -print 2>/dev/null)

# The shipped parameter and launch files: installed with snake_bringup through symlinks, which
# the find above does not follow.
CONFIG_DEPS := $(wildcard config/*.yaml launch/*.py)

# Environment for anything that runs ROS code from the venv: our prefix, loopback only.
ROS_ENV := AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

LINT_PATHS := $(wildcard src test bench launch examples)
DEMO_CMD ?= bash scripts/demo.sh

.PHONY: venv ros2cli test lint demo bench colcon clean distclean viewer-check

venv: $(INSTALL_STAMP)

# The real ROS 2 Jazzy command line (ros2 launch / run / topic / param / service) and launch_ros,
# from the jazzy sources beside the repository when they are there (CI has them): `make test`
# adds it to .venv so that the tests drive the suite the way users do; without the folder those
# tests skip, naming it. `make venv` alone does not install it.
ROS2CLI_DIR ?= $(abspath $(CURDIR)/../shared/ros2cli)
ROS2CLI_STAMP := $(VENV)/.ros2cli-installed

ros2cli: $(INSTALL_STAMP)
	@if [[ -f "$(ROS2CLI_DIR)/install.sh" ]]; then \
		if [[ ! -f $(ROS2CLI_STAMP) || ! -x $(VENV)/bin/ros2 ]]; then \
			echo "+ bash $(ROS2CLI_DIR)/install.sh $(VENV)"; \
			bash "$(ROS2CLI_DIR)/install.sh" $(VENV) | tail -n 1 | grep -qx ok; \
			touch $(ROS2CLI_STAMP); \
		fi; \
	else \
		echo "no $(ROS2CLI_DIR)/install.sh: the tests of the ros2 command line will skip"; \
	fi

$(PY):
	$(PYTHON) -m venv $(VENV)

$(REQ_STAMP): requirements.txt | $(PY)
	$(PIP) install --upgrade pip
	$(PIP) install -r requirements.txt
	touch $(VENV)/COLCON_IGNORE
	touch $@

# Non-editable installs (pip install -e installs no data files, so the ament index would not
# see the packages). Uninstall first and drop the install folders and in-tree build/ copies so
# that removed modules and stale caches (numba's, bytecode) do not survive a reinstall.
$(INSTALL_STAMP): $(REQ_STAMP) $(SRC_DEPS) $(CONFIG_DEPS) scripts/link-ros-executables.sh \
		scripts/warm_kernels.py
	$(PIP) uninstall --yes $(PKGS) >/dev/null 2>&1 || true
	site=$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'); \
	for p in $(PKGS); do rm -rf "$$site/$$p" "$(VENV)/lib/$$p" "$(VENV)/share/$$p"; done
	rm -rf $(foreach p,$(PKGS),src/$(p)/build src/$(p)/$(p).egg-info)
	$(PIP) install --no-deps --no-build-isolation --no-index $(addprefix ./src/,$(PKGS))
	rm -rf $(foreach p,$(PKGS),src/$(p)/build src/$(p)/$(p).egg-info)
	bash scripts/link-ros-executables.sh $(VENV) $(PKGS)
	$(ROS_ENV) $(PY) scripts/warm_kernels.py
	touch $@

lint: $(INSTALL_STAMP)
	$(VENV)/bin/ruff check $(LINT_PATHS)

# ruff, then pytest even when ruff found something (both reports are shown); fails if either did.
test: $(INSTALL_STAMP) ros2cli
	@rc=0; \
	echo "+ ruff check $(LINT_PATHS)"; \
	$(VENV)/bin/ruff check $(LINT_PATHS) || rc=1; \
	echo "+ $(ROS_ENV) $(PY) -m pytest"; \
	$(ROS_ENV) $(PY) -m pytest || rc=1; \
	if [[ $$rc -ne 0 ]]; then echo "make test: FAILED (see ruff and pytest output above)" >&2; fi; \
	exit $$rc

demo: $(INSTALL_STAMP)
	$(ROS_ENV) $(DEMO_CMD)

bench: $(INSTALL_STAMP)
	@shopt -s nullglob; \
	files=(bench/bench_*.py); \
	if [[ $${#files[@]} -eq 0 ]]; then echo "no bench/bench_*.py to run"; fi; \
	for f in "$${files[@]}"; do \
		echo "+ $(PY) $$f"; \
		$(ROS_ENV) $(PY) "$$f"; \
	done

# The suite in Foxglove Studio 1.48 (web, headless Chromium), live and from a bag; installs its
# tools into .cache/viewer-check on first use. Not part of `make test` (README: "Viewer check").
viewer-check: $(INSTALL_STAMP)
	bash scripts/viewer-check.sh $(if $(OUT),$(OUT),)

# `colcon build --merge-install` of src/ in a new temporary workspace (COLCON_WS=DIR: there
# instead; it must not exist), with the venv's colcon; prints how to source it.
colcon: $(INSTALL_STAMP)
	ws="$${COLCON_WS:-$$(mktemp -d -t snake-colcon-XXXXXX)}"; \
	bash scripts/colcon-build.sh $(VENV) "$$ws"

clean:
	rm -rf build install log .pytest_cache .ruff_cache $(foreach p,$(PKGS),src/$(p)/build)
	find . -path ./$(VENV) -prune -o -path ./.git -prune -o \
		\( -name '*.egg-info' -o -name __pycache__ \) -type d -print0 | xargs -0 rm -rf

distclean: clean
	rm -rf $(VENV)
