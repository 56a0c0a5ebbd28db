# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests run on the real pip ``bpy`` module; each test starts from an empty file.

Markers (declared in pytest.ini), and what keeps them honest:

- ``numpy``: the test needs no Blender file, so it skips the reset to an empty file (the
  reset costs about 0.2 s a test). Put ``pytestmark = pytest.mark.numpy`` in a module of
  numpy tests; a test in it that needs Blender says ``@pytest.mark.blender`` (the nearer mark
  wins). While a ``numpy`` test runs, ``bpy.data``, ``bpy.context`` and ``bpy.ops`` are
  closed: touching them fails the test, so a test that needs a fresh file cannot skip it.
- ``render``: the test renders, in this process or in a child process. Any test that starts a
  render without the marker fails, so ``-m "not render"`` leaves out every test that renders.
  Tests using the ``engine`` fixture are marked by it.
- ``eevee`` and ``osl``: the same for renders with EEVEE and with Cycles' OSL shading system
  (``osl`` is also put by hand on tests that compile OSL without rendering).
- ``slow``: set by hand on tests that take more than a few seconds without rendering.
"""

import importlib.util
import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

# EEVEE renders headless through Mesa's software OpenGL; this must be set before bpy loads.
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

import bpy  # noqa: E402
import pytest  # noqa: E402

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))  # tests' own helpers (imagetest, …)

ROOT = TESTS.parent
BLENDER = f"{bpy.app.version[0]}.{bpy.app.version[1]}"  # the Makefile's BLENDER value
RENDER_PROBE = TESTS / "render_probe"


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    session.config._bumpkit_exit_status = int(exitstatus)


def pytest_unconfigure(config):
    """After pytest's summary: leave without the 4.2 module's teardown crash (see compat)."""
    from bumpkit.addon.compat import exit_bpy_module

    if bpy.app.version < (5, 0, 0) and hasattr(config, "_bumpkit_exit_status"):
        exit_bpy_module(config._bumpkit_exit_status)


def pytest_configure(config):
    """Every render, here or in a child process, appends a line to one probe file (see render_probe)."""
    handle, name = tempfile.mkstemp(prefix="bumpkit-render-probe-")
    os.close(handle)
    probe = Path(name)
    os.environ["BUMPKIT_RENDER_PROBE"] = str(probe)
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(RENDER_PROBE), os.environ.get("PYTHONPATH")]))
    spec = importlib.util.spec_from_file_location("bumpkit_render_probe", RENDER_PROBE / "sitecustomize.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    handler = bpy.app.handlers.persistent(module.record_render)
    bpy.app.handlers.render_pre.append(handler)
    config._bumpkit_render_probe = probe
    config.add_cleanup(lambda: probe.unlink(missing_ok=True))


def pytest_collection_modifyitems(items):
    for item in items:
        if "engine" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.render)


def needs_blender(item):
    """False for a test marked ``numpy``, unless a nearer ``blender`` mark says otherwise."""
    nearest = next((m.name for m in item.iter_markers() if m.name in ("numpy", "blender")), "blender")
    return nearest == "blender"


class ClosedInNumpyTests:
    """Stands in for bpy.data, bpy.context and bpy.ops while a ``numpy`` test runs."""

    def __init__(self, name, uses):
        self._name, self._uses = name, uses

    def __getattr__(self, attribute):
        use = f"bpy.{self._name}.{attribute}"
        self._uses.append(use)
        raise RuntimeError(f"{use}: this test is marked numpy, so it runs without a fresh Blender file; "
                           "remove the mark (or mark the test blender) to use bpy")


@contextmanager
def closed_bpy():
    """bpy.data, bpy.context and bpy.ops closed; yields the list of attempted uses."""
    uses, names = [], ("data", "context", "ops")
    saved = {name: getattr(bpy, name) for name in names}
    for name in names:
        setattr(bpy, name, ClosedInNumpyTests(name, uses))
    try:
        yield uses
    finally:
        for name, value in saved.items():
            setattr(bpy, name, value)


def unmarked_renders(item, probe):
    """What the test rendered that its markers do not declare, as sentences."""
    lines = probe.read_text().split("\n")
    renders = [line.split() for line in lines if line]
    problems = []
    if renders and item.get_closest_marker("render") is None:
        problems.append(f"it rendered {len(renders)} time(s): mark it render")
    if any(engine.startswith("BLENDER_EEVEE") for engine, _ in renders) and item.get_closest_marker("eevee") is None:
        problems.append("it rendered with EEVEE: mark it eevee")
    if any(osl == "1" for _, osl in renders) and item.get_closest_marker("osl") is None:
        problems.append("it rendered with OSL: mark it osl")
    return problems


@pytest.fixture(autouse=True)
def fresh_file(request):
    """An empty file before every test that needs Blender, so no test sees another's data;
    afterwards, the check that the test's markers declare what it rendered."""
    probe = request.config._bumpkit_render_probe
    probe.write_text("")
    if needs_blender(request.node):
        from bumpkit import render

        yield render.reset()
    else:
        with closed_bpy() as uses:
            yield None
        if uses:
            pytest.fail(f"marked numpy but used {', '.join(sorted(set(uses)))}", pytrace=False)
    problems = unmarked_renders(request.node, probe)
    if problems:
        pytest.fail(f"{request.node.nodeid}: {'; '.join(problems)}", pytrace=False)


@pytest.fixture(params=["cycles", pytest.param("eevee", marks=pytest.mark.eevee)])
def engine(request):
    """Run a node-group test in both engines (such a test is marked render)."""
    return request.param


@contextmanager
def registered_addon():
    """Bumpkit registered (operators, panels, properties) for the duration."""
    import bumpkit

    bumpkit.register()
    try:
        yield
    finally:
        bumpkit.unregister()


@pytest.fixture
def addon():
    """Bumpkit registered, as when the extension is enabled."""
    with registered_addon():
        yield
