# Set-up and the two everyday jobs. `make demo` and `make test` both create .venv on first use;
# later runs reinstall only when pyproject.toml changed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT := out

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	# torch==2.13.0 first: these machines' package index holds it as a CPU build; a bare
	# `torch` requirement would pull a CUDA build of several GB from PyPI.
	$(BIN)/python -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/simtwo-bridge render --out $(OUT)/start.png
	$(BIN)/simtwo-bridge demo --out $(OUT)/demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_scene.py
	$(BIN)/python benchmarks/bench_ambiguity.py
	$(BIN)/python benchmarks/bench_collect.py
	$(BIN)/python benchmarks/bench_inference.py

clean:
	rm -rf $(VENV) $(OUT) *.egg-info
