# The README's two commands: `make run` (main job on the bundled defaults) and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip install -q -c constraints.txt
RUN_OUT ?= runs/main

.PHONY: run test bench clean

$(VENV)/bin/python:
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

# the main job needs the training stack (the `train` extra); the base install is the robot runtime's
$(VENV)/.train: pyproject.toml constraints.txt | $(VENV)/bin/python
	$(PIP) -e '.[train]'
	touch $@

$(VENV)/.all: pyproject.toml constraints.txt | $(VENV)/bin/python
	$(PIP) -e '.[all]'
	touch $@ $(VENV)/.train

run: $(VENV)/.train
	$(VENV)/bin/expertnav run --out $(RUN_OUT)

test: $(VENV)/.all
	$(VENV)/bin/lint-imports
	$(PY) -m pytest -q

bench: $(VENV)/.all
	$(VENV)/bin/expertnav bench sim --json
	$(VENV)/bin/expertnav bench train --json
	$(VENV)/bin/expertnav bench ceiling --json

clean:
	rm -rf $(VENV) runs
