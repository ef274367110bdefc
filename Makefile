# Two commands on a fresh machine (see README): `make repro` and `make test`.
# Each creates the virtual environment it needs (.venv) from pyproject.toml.
VENV ?= .venv
PYTHON ?= python3
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export PYTHONHASHSEED := 0

.PHONY: repro test bench profile env clean-env constraints

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[test]'
	touch $@

env: $(VENV)/.installed

repro: $(VENV)/.installed
	dvc repro

test: $(VENV)/.installed
	ruff check .
	pytest

bench: $(VENV)/.installed
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[bench]'
	python -m benchmarks.run

profile: $(VENV)/.installed  # the whole DAG, forced, cold decomposition cache (~50 min)
	$(VENV)/bin/pip install -q -c constraints.txt -e '.[bench]'
	python -m benchmarks.profile_stages

clean-env:
	rm -rf $(VENV)

constraints: $(VENV)/.installed
	( sed -n '1,3p' constraints.txt; $(VENV)/bin/pip freeze --exclude-editable | sed 's#^ruff @ .*#ruff==0.17.7#' ) > constraints.new && mv constraints.new constraints.txt
