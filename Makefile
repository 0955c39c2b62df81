# The two commands a new user needs: `make demo` and `make test`.
PYENV_PY := $(shell ls -d $$HOME/.pyenv/versions/3.12* 2>/dev/null | tail -n 1)
PYTHON ?= $(if $(PYENV_PY),$(PYENV_PY)/bin/python,python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo test bench lint format clean study

venv: $(STAMP)

# The C core (cdpr_drake/systems/cable_core.c) is compiled in place by the editable
# install, so an edit to it reinstalls too.
$(STAMP): pyproject.toml cdpr_drake/systems/cable_core.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: venv
	$(BIN)/cdpr-drake reproduce --out runs/reproduce

study: venv
	$(BIN)/cdpr-drake study future-work --out runs/future-work

test: venv
	$(BIN)/python -m pytest -q

bench: venv
	$(BIN)/python -m pip install --quiet -e ".[dev,bench]"
	$(BIN)/cdpr-drake bench --json bench.json

lint: venv
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) runs bench.json cdpr_drake/systems/cable_core*.so
