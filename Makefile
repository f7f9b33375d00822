# Two entry points: `make demo` (the comparison experiment) and `make test` (the whole suite).
# Both bootstrap .venv from requirements.txt (exact pins) and install this package into it.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.debc_ros-installed
ARGS ?=

.PHONY: all demo test bench lint clean

all: test

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	@$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@# setup.cfg puts the executables in lib/debc_ros (the ros2 run layout); link them into bin.
	@for exe in $(VENV)/lib/debc_ros/*; do ln -sf ../lib/debc_ros/$$(basename $$exe) $(VENV)/bin/; done
	@touch $(STAMP)

demo: $(STAMP)
	@$(PY) -m debc_ros.experiment --compare $(ARGS)

test: $(STAMP)
	@$(PY) -m pytest $(ARGS)

bench: $(STAMP)
	@for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log runs .pytest_cache
