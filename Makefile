# Two commands do all set-up on a fresh machine:  make demo  and  make test
PYTHON ?= python3.11
VENV ?= .venv
BPY ?= 4.5.4
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-bpy-$(BPY)

.PHONY: demo test test-bpy5 test-blender bench-viewport lint bench zip system-deps clean

demo: $(STAMP)
	$(BIN)/pointao render --demo argon --output out/demo.png
	@echo "wrote out/demo.png"

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q

# The same suite on Blender 5.0 (run before closing engine work).
test-bpy5:
	$(MAKE) test VENV=.venv-bpy5 BPY=5.0.1

# The real Blender program (Debian 13's 4.3.2, in a debootstrap tree cached outside the clone)
# with a window on Xvfb: tests_blender/. Needs root; skips with one line otherwise.
test-blender:
	@bash tools/test_blender.sh

# Viewport redraw times in that Blender (docs/benchmarks/viewport.md).
bench-viewport:
	@bash tools/test_blender.sh --bench

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python -m pip install -q --disable-pip-version-check -r requirements-bench.txt
	$(BIN)/python benchmarks/frame_cost.py

zip: $(STAMP)
	mkdir -p dist
	$(BIN)/python $$($(BIN)/python -c "import importlib.util as u, pathlib; print(sorted(pathlib.Path(u.find_spec('bpy').origin).parent.glob('*/scripts/addons_core/bl_pkg/cli/blender_ext.py'))[-1])") build --source-dir . --output-dir dist

system-deps:
	@bash tools/system_deps.sh

$(STAMP): Makefile pyproject.toml requirements-test.txt tools/system_deps.sh tools/fetch_wheels.sh tools/fetch_test_data.py
	@bash tools/system_deps.sh
	@command -v $(PYTHON) >/dev/null || { echo "$(PYTHON) is needed (bpy $(BPY) ships cp311 wheels only)"; exit 1; }
	@[ -x $(BIN)/python ] || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check bpy==$(BPY) -r requirements-test.txt
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-deps -e .
	# e57 declares numpy>=2 but runs on Blender's numpy 1.26 (tested); the extension bundles it the same way
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-deps e57==0.2.3
	PIP="$(BIN)/python -m pip" bash tools/fetch_wheels.sh
	$(BIN)/python tools/fetch_test_data.py
	@rm -f $(VENV)/.installed-bpy-*
	@touch $@

clean:
	rm -rf out build dist .pytest_cache
