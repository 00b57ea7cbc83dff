# Two entry points for a fresh clone:  `make demo`  and  `make test`.
# Each creates .venv (if missing), installs the pinned dependencies (requirements.lock), then runs.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast venv clean-venv

$(STAMP): requirements.lock pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet "pip==26.3" "setuptools==84.2.1"
	$(PY) -m pip install --quiet -r requirements.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(PY) -m graspopt.demo --out demo_output

test: $(STAMP)
	$(PY) -m pytest -n 2 tests
	GRASPOPT_NOTEBOOK_SMALL=1 $(PY) -m pytest -p no:cacheprovider --nbmake notebooks

test-fast: $(STAMP)   # every module, without the tests marked slow (under 2 minutes on 2 cores)
	$(PY) -m pytest -n 2 -m "not slow" tests

clean-venv:
	rm -rf $(VENV)
