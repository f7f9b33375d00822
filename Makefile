# Two entry points: `make demo` (the comparison experiment) and `make test` (the whole suite).
# Both bootstrap .venv from requirements.txt (exact pins) and install this package into it.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.debc_ros-installed
ARGS ?=

.PHONY: all demo test bench soak lint mutation clean

all: test

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	@$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@# setup.cfg puts the executables in lib/debc_ros (the ros2 run layout); link them into bin.
	@for exe in $(VENV)/lib/debc_ros/*; do ln -sf ../lib/debc_ros/$$(basename $$exe) $(VENV)/bin/; done
	@touch $(STAMP)

demo: $(STAMP)
	@$(PY) -m debc_ros.apps.experiment --compare $(ARGS)

test: $(STAMP)
	@$(PY) -m pytest $(ARGS)

# Mutation testing with mutmut (not part of `make test`; docs/testing.md has the results). What is
# mutated and which tests run is configured in setup.cfg [mutmut]; MUTANTS selects mutant names
# (globs, e.g. 'debc_ros.core.metrics*'), empty for all. The report lists the kill rate per
# module and every surviving mutant that docs/testing.md does not list as equivalent.
MUTANTS ?=
MUTATION_CHILDREN ?= 2

mutation: $(STAMP)
	@nice -n 19 $(VENV)/bin/mutmut run --max-children $(MUTATION_CHILDREN) $(MUTANTS)
	@$(PY) tools/mutation_report.py -o runs/mutation/report.txt

# Every benchmark but the soak run, which takes its --duration (30 min by default: make soak),
# and the stall stacks, which need py-spy and a stall (docs/benchmarks.md).
bench: $(STAMP)
	@for b in bench/bench_*.py; do case $$b in bench/bench_soak.py|bench/bench_stall_stacks.py) ;; \
	  *) $(PY) $$b || exit 1 ;; esac; done

soak: $(STAMP)
	$(PY) bench/bench_soak.py

clean:
	rm -rf $(VENV) build install log runs mutants .pytest_cache
