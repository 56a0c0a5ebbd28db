# SPDX-License-Identifier: GPL-3.0-or-later
# Bumpkit: set-up, tests, demo renders, packaging and benches.
#   make test              the whole suite on the current Blender (bpy 5.3.0, Python 3.13)
#   make test BLENDER=4.2  the same on the oldest supported Blender (bpy 4.2, Python 3.11)
#   make demo              render the examples headlessly into out/
#   make pictures          the README's pictures: the demo renders and the gallery (ONLY=NAME: one)
#   make package           dist/bumpkit-<version>.zip, built and validated by Blender's tool
#   make assets            the node-group asset library (node_groups/assets), built from the builders
# Every target runs `make setup` first, which is idempotent.

BLENDER ?= 5.3

ifeq ($(BLENDER),5.3)
  BPY_VERSION := 5.3.0
  PYTHON_VERSION := 3.13
  NUMPY_VERSION := 2.3.5
  VENV := .venv
else ifeq ($(BLENDER),4.2)
  BPY_VERSION := 4.2.23
  PYTHON_VERSION := 3.11
  NUMPY_VERSION := 1.26.4
  VENV := .venv-4.2
else
  $(error BLENDER=$(BLENDER): supported are 5.3 (default) and 4.2)
endif

OPENEXR_VERSION := 3.5.3
# openjd-model validates the job bundles of `bumpkit farm`; openjd-cli runs them (tests, --run-local);
# pytest-xdist runs the tests in PYTEST_JOBS processes (see `test`).
DEV_PACKAGES := pytest==9.2.0 pytest-xdist==3.9.0 matplotlib==3.10.8 openjd-model==0.13.0 openjd-cli==0.8.0
VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' blender_manifest.toml)
PY := $(VENV)/bin/python
STAMP := $(VENV)/.bumpkit-setup
BLENDER_EXT = $(PY) $(VENV)/lib/python$(PYTHON_VERSION)/site-packages/bpy/$(BLENDER)/scripts/addons_core/bl_pkg/cli/blender_ext.py
WHEEL_PLATFORMS := manylinux_2_28_x86_64 win_amd64 macosx_11_0_arm64
WHEEL_PYTHONS := 311 313
EXAMPLES := $(filter-out examples/contact_sheet.py,$(wildcard examples/*.py))
DIST ?= dist

.PHONY: setup test demo pictures package wheels assets bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	@.ci/system-deps
	@python=$$(.ci/find-python $(PYTHON_VERSION)) || exit 1; \
	  test -x $(PY) || $$python -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check \
	  bpy==$(BPY_VERSION) numpy==$(NUMPY_VERSION) OpenEXR==$(OPENEXR_VERSION) $(DEV_PACKAGES)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $@

# Two test processes: on 2 cores the suite takes about half the time of one process (each test
# has its own Blender state, so they share nothing but the built files, made here first);
# PYTEST_JOBS=0 runs the tests in this process. wheels and assets: the install test builds the
# extension zip, which bundles them.
PYTEST_JOBS ?= 2

test: setup wheels assets
	$(PY) -m pytest tests -n $(PYTEST_JOBS) $(PYTEST_ARGS)

demo: setup
	$(PY) -m bumpkit render $(EXAMPLES) --out-dir out --format png
	$(PY) examples/contact_sheet.py $(patsubst examples/%.py,out/%.png,$(EXAMPLES)) --out out/contact_sheet.png

# The README's pictures: the demo renders (256², PNG) and the gallery (examples/gallery, 1024 px
# JPEGs with their render times, see examples/gallery/render_gallery.py; about half an hour on
# 2 cores); `make pictures ONLY=car_paint` renders that gallery picture again and nothing else.
pictures: setup
ifeq ($(ONLY),)
	$(MAKE) --no-print-directory demo
	@mkdir -p examples/images
	cp out/*.png examples/images/
endif
	$(PY) examples/gallery/render_gallery.py $(if $(ONLY),--only $(ONLY))

wheels: setup
	@mkdir -p wheels
	@for py in $(WHEEL_PYTHONS); do for platform in $(WHEEL_PLATFORMS); do \
	  ls wheels/openexr-$(OPENEXR_VERSION)-cp$$py-cp$$py-$$platform.whl >/dev/null 2>&1 || \
	  $(PY) -m pip download --quiet --disable-pip-version-check --no-deps --only-binary=:all: \
	    --python-version $$py --platform $$platform -d wheels openexr==$(OPENEXR_VERSION) || exit 1; \
	done; done

# Written by the oldest supported Blender, so that every supported version reads the file;
# built again when a source it is made from (a builder, an OSL shader, the manifest, the Blender
# version here) is newer.
ASSET_LIBRARY := node_groups/assets/bumpkit_node_groups.blend
ASSET_SOURCES := $(shell find addon node_groups osl -name '*.py' -o -name '*.osl') blender_manifest.toml Makefile

assets: $(ASSET_LIBRARY)

$(ASSET_LIBRARY): $(ASSET_SOURCES)
	$(MAKE) --no-print-directory setup BLENDER=4.2
	.venv-4.2/bin/python -m bumpkit build-assets

package: setup wheels assets
	@mkdir -p $(DIST)
	rm -f $(DIST)/bumpkit-$(VERSION).zip
	$(BLENDER_EXT) build --source-dir . --output-dir $(DIST)
	$(BLENDER_EXT) validate $(DIST)/bumpkit-$(VERSION).zip

BENCHES := render dspatch normals pom brick sps patterns build cost flakes cone early_out lod repeat

# The full benches (tens of minutes on 2 cores), then the README tables made from their reports;
# `make bench BENCHES=pom` runs one.
bench: setup
	@for technique in $(BENCHES); do $(PY) -m bumpkit bench $$technique --out bench/$$technique.json || exit 1; done
	$(PY) -m bumpkit docs

clean:
	rm -rf dist out wheels tests/failures tests/.pytest_cache node_groups/assets
