# ErgoReach: the two commands a fresh machine needs are `make demo` and `make test`.
# Each creates the virtual environments it needs on first use (ignored by git):
#   .venv     Blender 5.0 (bpy 5.0.1) with the core's dependencies and the dev tools
#   .venv-42  Blender 4.2 LTS (bpy 4.2.23, NumPy 1.24.3), the oldest supported Blender
#   .venv-45  Blender 4.5 LTS (bpy 4.5.17), the middle one
#   .venv-51  Blender 5.1 (bpy 5.1.2, NumPy 2.3.4), the first on Python 3.13
#   .venv-52  Blender 5.2 LTS (bpy 5.2.4, NumPy 2.3.4)
#   .venv-53  Blender 5.3 (bpy 5.3.1, NumPy 2.3.4), the newest

PYTHON ?= python3.11
# Blender 5.1 and later run Python 3.13 (PYENV_VERSION picks it where pyenv provides it).
PYTHON313 ?= PYENV_VERSION=3.13 python3.13
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The other Blender lines' venvs, .venv-<line> (their pattern rule is below).
LINES := 42 45 51 52 53
LINE_STAMPS := $(foreach v,$(LINES),.venv-$(v)/.installed)
# The test suites `make test` runs, two at a time, the longest first (see test).
SUITES := test-50 test-53 test-42 test-52 test-51 test-45

.PHONY: venv venv42 demo test $(SUITES) lint build bench clean

$(STAMP): requirements.txt requirements-dev.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements-dev.txt
	touch $(STAMP)

# A Blender line's venv (.venv-42 ... .venv-53) from its requirements file, on the Python that
# line runs: 3.11 for Blender 4.x, 3.13 for 5.1 and later.
.venv-%/.installed: requirements-blender%.txt
	$(if $(filter 4%,$*),$(PYTHON),$(PYTHON313)) -m venv .venv-$*
	.venv-$*/bin/python -m pip install --quiet --upgrade pip
	.venv-$*/bin/python -m pip install --quiet -r $<
	touch $@

venv: $(STAMP)

venv42: .venv-42/.installed

# The demo scene: workstation, mannequin, the bundled trial imported and fitted, four reaches
# baked, out/demo.blend saved and frames rendered with Cycles on the CPU (out/frame_*.png).
demo: $(STAMP)
	$(PY) .ci/blender_command.py demo --out out

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

# Everything on Blender 5.0, on 5.3 (Python 3.13, NumPy 2) and on 4.2 LTS (NumPy 1.24.3), and
# the add-on tests again on Blender 5.2 LTS, 5.1 and 4.5 LTS: two suites at a time (one per
# core), the longest first; each suite's output is printed whole when it ends, and any failure
# fails the target.
# -k: a failing suite does not cancel those not yet started (make still fails); the output is
# synchronised where make can (GNU make 4.0 and later; macOS's 3.81 interleaves it).
# The venvs are installed two at a time too, and lint runs as soon as .venv is there.
SYNC := $(if $(filter output-sync,$(.FEATURES)),--output-sync=target)
test:
	$(MAKE) --no-print-directory -j2 $(SYNC) lint $(LINE_STAMPS)
	$(MAKE) --no-print-directory -k -j2 $(SYNC) $(SUITES)

test-50: $(STAMP)
	$(PY) -m pytest
test-53: .venv-53/.installed
	.venv-53/bin/python -m pytest -p no:cacheprovider
test-52: .venv-52/.installed
	.venv-52/bin/python -m pytest tests/blender -p no:cacheprovider
test-51: .venv-51/.installed
	.venv-51/bin/python -m pytest tests/blender -p no:cacheprovider
test-45: .venv-45/.installed
	.venv-45/bin/python -m pytest tests/blender -p no:cacheprovider
test-42: .venv-42/.installed
	.venv-42/bin/python -m pytest -p no:cacheprovider

# The release build: one zip per platform in dist/, wheels fetched into wheels/.
build: $(STAMP)
	$(PY) .ci/build_extension.py

bench: $(STAMP)
	$(PY) bench/bench_core.py
	$(PY) bench/bench_rom.py
	$(PY) bench/bench_assess.py
	$(PY) bench/bench_fit.py
	$(PY) bench/bench_blender.py

clean:
	rm -rf $(VENV) $(foreach v,$(LINES),.venv-$(v)) out dist build wheels .pytest_cache .mypy_cache .ruff_cache
