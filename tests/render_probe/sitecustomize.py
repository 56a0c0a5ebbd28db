# SPDX-License-Identifier: GPL-3.0-or-later
"""Report renders of the tests' child processes (Python runs this file at start-up).

The tests' conftest puts this folder on PYTHONPATH and names a file in BUMPKIT_RENDER_PROBE;
once a child imports bpy, every render it starts appends one line, "<engine> <osl 0|1>", so
conftest can fail a test that renders in a subprocess without the ``render`` marker.
"""

import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys

PROBE = os.environ.get("BUMPKIT_RENDER_PROBE")


def record_render(scene, *_):
    osl = scene.render.engine == "CYCLES" and bool(scene.cycles.shading_system)
    with open(PROBE, "a") as probe:
        probe.write(f"{scene.render.engine} {int(osl)}\n")


class _AfterBpyImport(importlib.abc.MetaPathFinder):
    """Finds bpy as usual, then adds a persistent render_pre handler once it has loaded."""

    def find_spec(self, name, path=None, target=None):
        if name != "bpy":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        exec_module = spec.loader.exec_module

        def exec_and_watch(module):
            exec_module(module)
            handler = module.app.handlers.persistent(record_render)
            module.app.handlers.render_pre.append(handler)

        spec.loader.exec_module = exec_and_watch
        return spec


def _run_the_next_sitecustomize():
    """This file hides any other sitecustomize (a distribution's) from the children: run it
    (not another copy of this one, as a test run in a child process puts its own on the path)."""
    path = [entry for entry in sys.path if os.path.basename(os.path.abspath(entry or ".")) != "render_probe"]
    spec = importlib.machinery.PathFinder.find_spec("sitecustomize", path)
    if spec is not None:
        spec.loader.exec_module(importlib.util.module_from_spec(spec))


if __name__ == "sitecustomize":  # a child's start-up; conftest only borrows record_render
    if PROBE:
        sys.meta_path.insert(0, _AfterBpyImport())
    _run_the_next_sitecustomize()
