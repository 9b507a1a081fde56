# dog_gait developer targets. `make test` and `make demo` bootstrap .venv themselves.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# Blender 4.2 LTS for the add-on's tests on the oldest Blender it supports.
VENV42 := .venv-bpy42
PY42 := $(VENV42)/bin/python
# Each environment is marked installed for the contents of its requirements file, not its date,
# so that a fresh clone, or a .venv linked from another checkout, is not rebuilt for nothing.
digest = $(shell $(PYTHON) -c "import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], 'rb').read()).hexdigest()[:16])" $(1))
INSTALLED := $(VENV)/.installed-$(call digest,requirements-dev.txt)
INSTALLED42 := $(VENV42)/.installed-$(call digest,requirements-bpy42.txt)
BLENDER_TESTS := tests/test_blender_addon.py tests/test_blender_live.py tests/test_blender_path.py
# The tests that need neither bpy nor a built extension.
CORE_TESTS := $(filter-out tests/test_blender_% tests/test_render.py tests/test_bench.py tests/test_build.py,\
  $(wildcard tests/test_*.py))
BPY_SCRIPTS = $(VENV)/lib/python3.11/site-packages/bpy/5.0/scripts
BLENDER_EXT = $(BPY_SCRIPTS)/addons_core/bl_pkg/cli/blender_ext.py
# A real Blender, when given (BLENDER=/path/to/blender) or found on PATH; else the .venv module.
BLENDER ?= $(shell command -v blender 2>/dev/null)

SCIPY_VERSION := 1.15.3
WHEEL_PLATFORMS := manylinux_2_17_x86_64 macosx_12_0_arm64 macosx_10_13_x86_64 win_amd64
WHEELS_STAMP := wheels/.scipy-$(SCIPY_VERSION)
DIST_DIR ?= dist

.PHONY: setup setup42 lint test test-core demo bench validate dist wheels clean

setup: $(INSTALLED)

setup42: $(INSTALLED42)

$(INSTALLED42):
	$(PYTHON) -m venv $(VENV42)
	$(PY42) -m pip install --quiet --upgrade pip
	$(PY42) -m pip install --quiet -r requirements-bpy42.txt
	rm -f $(VENV42)/.installed*
	touch $@

$(INSTALLED):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements-dev.txt
	rm -f $(VENV)/.installed*
	touch $@

# scipy wheels bundled in the extension (Blender ships numpy, not scipy): cp311, for numpy 1.26.
wheels: $(WHEELS_STAMP)

$(WHEELS_STAMP): | setup
	mkdir -p wheels
	for platform in $(WHEEL_PLATFORMS); do \
	  $(PY) -m pip download --quiet --no-deps --only-binary=:all: --dest wheels \
	    --python-version 3.11 --implementation cp --abi cp311 --platform $$platform \
	    scipy==$(SCIPY_VERSION) || exit 1; \
	done
	touch $@

# The style and the static checks of pyproject.toml's [tool.ruff].
lint: setup
	$(PY) -m ruff check .

# Everything on Blender 5.0, then the add-on's tests again on Blender 4.2 LTS.
test: lint setup42 wheels
	$(PY) -m pytest
	$(PY42) -m pytest $(BLENDER_TESTS)
	$(PY42) -m pytest tests/test_blender_retarget.py

# The core alone, for the edit-run loop: no bpy, and not the tests marked slow (pytest.ini).
test-core: setup
	DOG_GAIT_TEST_CORE=1 $(PY) -m pytest -m "not slow" $(CORE_TESTS)

# The demo: a trot over three hurdles and an agility course (a gallop along a serpentine over
# twelve bars), rendered headless with Workbench side by side, each into DEMO_OUT/<its name>/
# (out/demo/, out/agility/), each line of their progress led by the course's name. With a real
# Blender (BLENDER=... or `blender` on PATH) they run inside it; else in the .venv's bpy.
DEMO_COURSES ?= demo/demo.json demo/agility.json
DEMO_OUT ?= out
DEMO_ARGS ?=
RUN_IN_BLENDER = import sys; sys.path.insert(0, '.'); from dog_gait.__main__ import main; sys.exit(main(sys.argv[sys.argv.index('--') + 1:]))
ifneq ($(strip $(BLENDER)),)
RENDER = $(BLENDER) -b --python-expr "$(RUN_IN_BLENDER)" -- render
else
RENDER = $(PY) -m dog_gait render
endif

demo: setup
ifdef DEMO_COURSE
	$(error DEMO_COURSE is now DEMO_COURSES, a list of course files, each rendered into DEMO_OUT/<its name>/)
endif
	@mkdir -p "$(DEMO_OUT)"; \
	trap 'trap - INT TERM; kill 0' INT TERM; \
	for course in $(DEMO_COURSES); do \
	  name=$$(basename "$$course" .json); rm -f "$(DEMO_OUT)/$$name.status"; \
	  { $(RENDER) "$$course" --out "$(DEMO_OUT)/$$name" $(DEMO_ARGS) 2>&1; echo $$? > "$(DEMO_OUT)/$$name.status"; } \
	    | awk -v lead="$$name: " '{ print lead $$0; fflush() }' & \
	done; wait; \
	failed=0; for course in $(DEMO_COURSES); do \
	  name=$$(basename "$$course" .json); \
	  if [ "$$(cat "$(DEMO_OUT)/$$name.status" 2>/dev/null)" != 0 ]; then echo "demo: $$course failed"; failed=1; fi; \
	  rm -f "$(DEMO_OUT)/$$name.status"; \
	done; exit $$failed

# Speed, measured: bench/results.json and a table (each figure the median of 5 runs).
bench: setup
	$(PY) bench/bench.py --runs 5

validate: setup wheels
ifneq ($(strip $(BLENDER)),)
	$(BLENDER) --command extension validate .
else
	$(PY) $(BLENDER_EXT) validate .
endif

dist: setup wheels
	mkdir -p $(DIST_DIR)
ifneq ($(strip $(BLENDER)),)
	$(BLENDER) --command extension build --split-platforms --source-dir . --output-dir $(DIST_DIR)
else
	$(PY) $(BLENDER_EXT) build --split-platforms --source-dir . --output-dir $(DIST_DIR)
endif
	$(PY) tools/check_dist.py $(DIST_DIR)

clean:
	rm -rf dist out .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
