# SPDX-License-Identifier: GPL-3.0-or-later
"""The numpy references and the command line import without Blender.

Every module of ``addon/core`` (found by listing the folder, so a new one is covered) and the
modules below run under plain Python with numpy: the benches, the bakes and the CLI's numpy
commands use them outside Blender. A child process imports them with Blender's modules hidden.
"""

import json
import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.numpy  # no Blender file: see conftest

BLENDER_MODULES = ("bpy", "_bpy", "bpy_types", "bpy_extras", "mathutils", "bmesh", "gpu")
BPY_FREE = (
    "bumpkit",  # the extension's entry point imports the add-on only when Blender enables it
    "bumpkit.addon.exr",
    "bumpkit.addon.files",
    "bumpkit.addon.pngio",
    "bumpkit.addon.patterns_osl",
    "bumpkit.addon.patchmap_command",
    "bumpkit.addon.normals_command",
    "bumpkit.addon.pipelines.normals",  # Blender only to read images other than EXR
    "bumpkit.addon.pipelines.patchmap",
    "bumpkit.addon.cli",
)

# Hides Blender's modules, imports each named module and prints {module: error} for those that
# needed one; then builds the CLI's parser, which imports every command module.
IMPORT_WITHOUT_BLENDER = """
import importlib, json, sys
HIDDEN = set(sys.argv[1].split(","))

class HideBlender:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ImportError(f"imports Blender's {name}")

sys.meta_path.insert(0, HideBlender())
failed = {}
for name in sys.argv[2:]:
    try:
        importlib.import_module(name)
    except ImportError as error:
        failed[name] = str(error)
try:
    importlib.import_module("bumpkit.addon.cli").build_parser()
except ImportError as error:
    failed["the CLI's command modules"] = str(error)
print(json.dumps(failed))
"""


def core_modules():
    """Every module of ``addon/core``, in its packages too (``core/patterns/spec.py``)."""
    folder = ROOT / "addon" / "core"
    parts = (p.relative_to(folder).with_suffix("").parts for p in folder.rglob("*.py"))
    names = (".".join(("bumpkit.addon.core", *part)) for part in parts)
    return sorted(name.removesuffix(".__init__") for name in names)


def test_numpy_references_and_the_cli_import_without_blender():
    modules = [*core_modules(), *BPY_FREE]
    assert "bumpkit.addon.core.pom" in modules and len(modules) > 10
    run = subprocess.run([sys.executable, "-c", IMPORT_WITHOUT_BLENDER, ",".join(BLENDER_MODULES), *modules],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    failed = json.loads(run.stdout.strip().splitlines()[-1])
    assert failed == {}, failed
