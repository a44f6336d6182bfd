PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test bench study clean

$(BIN)/python:
	$(shell command -v $(PY) >/dev/null 2>&1 && echo $(PY) || echo python3) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[test]"
	touch $@

run: $(VENV)/.installed
	$(BIN)/bipedjax reproduce --out results/reproduce

test: $(VENV)/.installed-test
	$(BIN)/ruff check . && $(BIN)/ruff format --check .   # lint and format, line length 100
	$(BIN)/python -m pytest -n 2 --dist loadfile   # two workers, one test file each at a time

bench: $(VENV)/.installed-test
	$(BIN)/python -m pip install -q -e ".[bench]"
	$(BIN)/python benchmarks/fitness_throughput.py

clean:
	rm -rf $(VENV) results
