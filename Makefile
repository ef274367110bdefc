# Two commands on a fresh machine (see README): `make repro` and `make test`.
# Each creates the virtual environment it needs (.venv) from pyproject.toml.
VENV ?= .venv
PYTHON ?= python3
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export PYTHONHASHSEED := 0

.PHONY: repro test bench env clean-env

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e '.[test]'
	touch $@

env: $(VENV)/.installed

repro: $(VENV)/.installed
	dvc repro

test: $(VENV)/.installed
	ruff check .
	pytest

bench: $(VENV)/.installed
	python -m benchmarks.run

clean-env:
	rm -rf $(VENV)
