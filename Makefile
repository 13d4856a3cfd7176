# Two commands matter on a fresh machine: `make demo` and `make test` (see README.md).
# The virtual environment holds the simulator, the detector (PyTorch, about 5 GB) and the
# dev tools; it is made once and refreshed when pyproject.toml changes.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: demo render test lint typecheck docs bench clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/pip install --quiet -e '.[dev,ray,detect,dm,rl,onnx]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/dfsu reproduce --out out/reproduce-quick --preset quick

render: $(VENV)/.installed
	$(BIN)/kitchen-sim render --seed 0 --out out/kitchen-seed0

lint: $(VENV)/.installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

typecheck: $(VENV)/.installed
	$(BIN)/mypy

docs: $(VENV)/.installed
	$(BIN)/mkdocs build --strict --quiet

test: lint typecheck docs
	$(BIN)/pytest

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/render_bench.py
	$(BIN)/python benchmarks/generate_bench.py
	$(BIN)/python benchmarks/env_bench.py

clean:
	rm -rf $(VENV) out site .pytest_cache .mypy_cache .ruff_cache
