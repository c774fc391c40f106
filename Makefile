# Every target bootstraps .venv when it is missing (Python >= 3.11 and a C/C++ compiler for tf2_msgs).
VENV ?= .venv
PYTHON ?= $(shell for p in python3.13 python3.12 python3.11 python3; do \
	command -v $$p >/dev/null && $$p -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null && echo $$p && break; done)
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow bench lint clean

$(STAMP): pyproject.toml ros2_ws/interfaces/build.py
	@test -n "$(PYTHON)" || { echo "error: Python >= 3.11 not found on PATH" >&2; exit 2; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,cluster]'
	$(BIN)/python ros2_ws/interfaces/build.py tf2_msgs  # /tf's message type: not on PyPI, built with rosidl (needs cc, c++)
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/hybridpos run ros2_ws/programs/mousehole.ngc --strategy frequency_split --bag bags/demo_mousehole.mcap

test: $(STAMP)
	-$(BIN)/python -m trajectory_node.linuxcnc_tree  # the oracle tier's LinuxCNC (cached); if it fails, that tier says why
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: $(STAMP)
	@missed=""; for b in graph realtime batch plant gcode score compensator sweep accuracy bagread; do \
		$(BIN)/hybridpos bench $$b || missed="$$missed $$b"; done; \
	test -z "$$missed" || { echo "make bench: required bounds missed in:$$missed" >&2; exit 1; }

clean:
	rm -rf $(VENV) build *.egg-info
