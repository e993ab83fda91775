# warpcam: two commands on a fresh machine. Both create .venv and install everything in ONE pip resolve
# (bpy on Python 3.11 pins numpy<2, on 3.13 needs numpy>=2.2; a later separate install could change NumPy
# under bpy). The venv's Python: 3.13 when this machine has it, else 3.11 (the two Pythons bpy has wheels
# for; tools/find_python.sh looks on PATH, in pyenv and in uv); `make test PYTHON=python3.11` to choose.
PYTHON ?= $(shell bash tools/find_python.sh 3.13 3.11)
VENV := .venv
PY := $(VENV)/bin/python
VERSION_OF = $(shell '$(1)' -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
ifeq ($(origin PYTHON),command line)
# PYTHON=python3.13 where only pyenv has it (its shim answers only when PYENV_VERSION selects it): found there
ifeq ($(call VERSION_OF,$(PYTHON)),)
override PYTHON := $(or $(shell bash tools/find_python.sh $(patsubst python%,%,$(notdir $(PYTHON)))),$(PYTHON))
endif
PYVER := $(call VERSION_OF,$(PYTHON))
else
# no PYTHON given: an existing .venv keeps its Python
PYVER := $(or $(call VERSION_OF,$(PY)),$(call VERSION_OF,$(PYTHON)))
endif
# the stamp names the venv's Python: another one (PYTHON=...) makes the venv again
STAMP := $(VENV)/.installed-$(PYVER)

.PHONY: demo test lint install clean bench addon blender-matrix docs

$(STAMP): pyproject.toml setup.py
	@test -n "$(PYVER)" || { echo "need Python 3.13 or 3.11 (the Pythons bpy has wheels for); none found (or $(PYTHON) does not run): pass PYTHON=/path/to/python"; exit 1; }
	@if [ -x $(PY) ] && [ "$$($(PY) -c 'import sys; print("%d.%d" % sys.version_info[:2])')" != "$(PYVER)" ]; then echo "$(VENV) is another Python than $(PYTHON) ($(PYVER)): recreating it"; rm -rf $(VENV); fi
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[all]"
	rm -f $(VENV)/.installed*
	touch $(STAMP)

install: $(STAMP)

# The documentation site: the docs extra into .venv (once), then a strict MkDocs build into ./site/.
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install -q -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build

demo: $(STAMP)
	$(VENV)/bin/warpcam demo

lint: $(STAMP)
	$(VENV)/bin/ruff check warpcam tests benchmarks blender_addon scenes tools
	$(VENV)/bin/mypy

test: $(STAMP) lint
	$(PY) -m pytest -q --doctest-modules warpcam tests

bench: $(STAMP)
	$(PY) benchmarks/run.py

# The add-on zips need only a Python ≥ 3.8 (standard library), not the development venv.
addon:
	$(or $(PYTHON),python3) blender_addon/build_zip.py
	$(or $(PYTHON),python3) blender_addon/build_zip.py --legacy

# Not part of `make test`: the Blender tests against bpy 4.2 LTS, 4.5, 5.0, 5.2 and 5.3, each in its own cached
# venv under .blender-matrix/ (several GB of downloads the first time); prints the table the README shows.
blender-matrix:
	$(or $(PYTHON),python3) tools/blender_matrix.py

clean:
	rm -rf $(VENV) out dist site .pytest_cache .hypothesis
