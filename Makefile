# Two commands matter on a fresh machine: `make demo` and `make test` (see README.md).
# The virtual environment holds the simulator, the detector (PyTorch, about 5 GB) and the
# dev tools; it is made once and refreshed when pyproject.toml changes.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: demo render test test-kernels lint typecheck docs bench clean lerobot yolo

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/pip install --quiet -e '.[dev,ray,detect,dm,rl,onnx]'
	touch $@

# kitchen-sim demos writes LeRobot datasets; LeRobot pins an older torch: its own venv
LEROBOT := .venv-lerobot
$(LEROBOT)/.installed: pyproject.toml
	$(PYTHON) -m venv $(LEROBOT)
	$(LEROBOT)/bin/pip install --quiet --upgrade pip
	$(LEROBOT)/bin/pip install --quiet -e '.[lerobot]'
	touch $@

lerobot: $(LEROBOT)/.installed

# an outside detector on the benchmark (benchmarks/yolo_baseline.py): Ultralytics brings
# opencv-python, whose cv2 would replace the one selective search needs, so its own venv
YOLO := .venv-yolo
$(YOLO)/.installed:
	$(PYTHON) -m venv $(YOLO)
	$(YOLO)/bin/pip install --quiet --upgrade pip
	$(YOLO)/bin/pip install --quiet 'ultralytics>=8.3,<9'
	touch $@

yolo: $(YOLO)/.installed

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

test: lint typecheck docs $(LEROBOT)/.installed
	$(BIN)/pytest
	$(LEROBOT)/bin/pytest tests/test_demos.py

# the tests that train, again under PyTorch's default, AVX2 and AVX-512 CPU kernels
test-kernels: $(VENV)/.installed
	.ci/kernels

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/render_bench.py
	$(BIN)/python benchmarks/generate_bench.py
	$(BIN)/python benchmarks/env_bench.py

clean:
	rm -rf $(VENV) $(LEROBOT) $(YOLO) out site .pytest_cache .mypy_cache .ruff_cache
