# warpcam: two commands on a fresh machine. Both create .venv and install everything in ONE pip resolve
# (bpy on Python 3.11 pins numpy<2; a later separate install of OpenImageIO/OpenCV would upgrade NumPy).
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint install clean bench addon

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (bpy wheels exist for Python 3.11 only)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/warpcam demo

lint: $(STAMP)
	$(VENV)/bin/ruff check warpcam tests benchmarks blender_addon scenes

test: $(STAMP) lint
	$(PY) -m pytest -q --doctest-modules warpcam tests

bench: $(STAMP)
	$(PY) benchmarks/run.py

addon: $(STAMP)
	$(PY) blender_addon/build_zip.py
	$(PY) blender_addon/build_zip.py --legacy

clean:
	rm -rf $(VENV) out dist .pytest_cache .hypothesis
