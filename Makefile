# Two commands for a new user: `make run` and `make test`. Everything else is set up on demand.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv run test bench clean

venv: $(STAMP)

# Reinstall only when the project's own dependency list changes.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@# MAVProxy, a real third-party peer for the interop tests: --no-deps skips ~1.5 GB of GUI libraries
	@# (opencv, vtk, wx) that a headless MAVProxy never imports; its few runtime needs are in the test extra.
	$(PY) -m pip install --quiet --no-deps mavproxy==1.8.75
	@touch $(STAMP)

run: venv
	$(VENV)/bin/sitl-iasmc run --scenario paper-attitude --controller all --out out/paper-attitude

test: venv
	$(PY) -m pytest -q

bench: venv
	$(VENV)/bin/sitl-iasmc bench all

clean:
	rm -rf out build *.egg-info
