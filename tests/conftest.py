# SPDX-License-Identifier: GPL-3.0-or-later
"""Tests run on the real pip ``bpy`` module; each test starts from an empty file.

Markers (declared in pytest.ini), and what keeps them honest:

- ``numpy``: the test needs no Blender file, so it skips the reset to an empty file. Put ``pytestmark = pytest.mark.numpy`` in a module of
  numpy tests; a test in it that needs Blender says ``@pytest.mark.blender`` (the nearer mark
  wins; ``render`` counts as ``blender``). While a ``numpy`` test runs, ``bpy.data``,
  ``bpy.context`` and ``bpy.ops`` are closed: touching them fails the test, so a test that
  needs a fresh file cannot skip it.
- ``render``: the test renders, in this process or in a child process. conftest marks the
  tests that call a render function (``render``, ``render_to_file``, ... found in the source
  of the test and of the module's functions it calls) and the tests of both engines; any other
  test that starts a render fails, in every run, so ``-m "not render"`` runs no render.
- ``eevee`` and ``osl``: renders with EEVEE and with Cycles' OSL shading system. The
  ``engine`` fixture marks its EEVEE half; a test that renders with either unmarked fails in a
  run whose ``-m`` leaves the marker out (``osl`` also goes by hand on tests that compile OSL
  without rendering).
- ``slow``: set by hand on tests that take more than a few seconds without rendering; the
  summary names the unmarked tests that took longer than SLOW_SECONDS.

Renders are seen by a render_pre handler, here and in child processes (``render_probe/``).

The empty file: Blender's factory reset (``read_factory_settings``) also reads the factory
preferences and so disables and re-registers every add-on (0.06 s on 5.3, 0.2 s on 4.2). A test
that renders gets it; any other test gets the factory startup file alone (``read_homefile``,
0.01 s), which leaves the preferences as they are, so before such a test conftest compares the
preferences with the factory ones and resets fully when a test before changed them.
``test_fresh_file.py`` checks that both resets give the same file and preferences.
"""

import ast
import contextlib
import functools
import importlib.util
import io
import os
import subprocess
import sys
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path

# EEVEE renders headless through Mesa's software OpenGL; this must be set before bpy loads.
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

import bpy  # noqa: E402
import pytest  # noqa: E402
from _pytest.mark.expression import Expression  # noqa: E402  (what -m uses)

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


SLOW_SECONDS = 5.0  # a test that takes longer without rendering should be marked slow


def pytest_terminal_summary(terminalreporter):
    """Name the tests that took long but are marked neither slow nor render."""
    unmarked = [report for report in terminalreporter.getreports("passed") + terminalreporter.getreports("failed")
                if report.when == "call" and report.duration > SLOW_SECONDS
                and not {"slow", "render"} & set(report.keywords)]
    if unmarked:
        terminalreporter.section("tests to mark slow")
        for report in unmarked:
            terminalreporter.write_line(f"{report.duration:.1f} s  {report.nodeid}")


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


# Calls that start a render: the driver's render functions and Blender's operator.
RENDER_CALLS = {"render", "render_to_file", "render_file", "render_batch", "run_job"}


def _bumpkit_imports(nodes, package):
    """{local name: module} of a module's imports (``nodes``) from Bumpkit; ``from a import b``
    gives a.b, which names a submodule or a function of a."""
    names = {}
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name("." * node.level + (node.module or ""), package) if node.level \
                else node.module
            names.update({alias.asname or alias.name: f"{base}.{alias.name}" for alias in node.names})
        else:
            names.update({alias.asname: alias.name for alias in node.names if alias.asname})
    return {name: module for name, module in names.items() if module.startswith("bumpkit.")}


def _imports_and_calls(tree):
    """A module's import statements, and {function name: the targets of the calls in it (in the
    functions it defines too)}, in one pass over the tree."""
    imports, calls = [], {}

    def visit(node, functions):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            imports.append(node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            calls.setdefault(node.name, [])
            functions = (*functions, node.name)
        elif isinstance(node, ast.Call):
            for function in functions:
                calls[function].append(node.func)
        for child in ast.iter_child_nodes(node):
            visit(child, functions)

    visit(tree, ())
    return imports, calls


@functools.cache
def _source(module):
    """A Bumpkit module's file and package, or None for a name that is not a module."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not (spec.origin or "").endswith(".py"):
        return None
    return spec.origin, module if spec.submodule_search_locations else module.rpartition(".")[0]


def _calls_render(module, function):
    """Whether ``module.function`` renders; ``module`` may also be ``package.function``."""
    source = _source(module) or _source(module.rpartition(".")[0])
    if source is None:
        return False
    if _source(module) is None:  # module was package.function
        function = module.rpartition(".")[2]
    return function in rendering_functions(*source)


_being_read = set()


_read = set()  # every module file rendering_functions has parsed


@functools.cache
def rendering_functions(path, package=""):
    """Names of the functions in a module that call a render function, directly, through other
    functions of the module or through functions of the Bumpkit modules it imports."""
    if path in _being_read:  # an import cycle: what the first reading finds
        return frozenset()
    _being_read.add(path)
    _read.add(path)
    import_nodes, calls = _imports_and_calls(ast.parse(Path(path).read_text(), filename=str(path)))
    imports = _bumpkit_imports(import_nodes, package)
    called, rendering = {}, set()
    for function, targets in calls.items():
        names = called.setdefault(function, set())
        for target in targets:
            if isinstance(target, ast.Attribute):
                names.add(target.attr)
                owner = imports.get(getattr(target.value, "id", None))
                if owner and _calls_render(owner, target.attr):
                    rendering.add(function)
            elif isinstance(target, ast.Name):
                names.add(target.id)
                if target.id in imports and _calls_render(imports[target.id], target.id):
                    rendering.add(function)
    rendering |= {name for name, names in called.items() if names & RENDER_CALLS}
    while grown := {name for name, names in called.items() if names & rendering} - rendering:
        rendering |= grown
    _being_read.discard(path)
    return frozenset(rendering)


def _file_stamp(path):
    try:
        stat = os.stat(path)
    except OSError:
        return None
    return [stat.st_mtime_ns, stat.st_size]


RENDERING_CACHE = "bumpkit/rendering-functions"


def rendering_functions_of(config, paths):
    """{test module path: its rendering functions}, from pytest's cache while no module file that
    was read for them has changed (the parse is most of the collection's own time)."""
    cache = getattr(config, "cache", None)  # none with -p no:cacheprovider
    stored = cache.get(RENDERING_CACHE, None) if cache else None
    if (stored and sorted(stored["rendering"]) == sorted(paths)
            and all(_file_stamp(path) == stamp for path, stamp in stored["stamps"].items())):
        return {path: frozenset(functions) for path, functions in stored["rendering"].items()}
    rendering = {path: rendering_functions(path) for path in paths}
    if cache:
        cache.set(RENDERING_CACHE, {"stamps": {path: _file_stamp(path) for path in sorted(_read)},
                                    "rendering": {path: sorted(functions) for path, functions in rendering.items()}})
    return rendering


def pytest_collection_modifyitems(config, items):
    """Mark render the tests that call a render function (seen in the source) and the tests of
    both engines; osl and eevee the tests whose name or parameters say so. The check in
    fresh_file catches what these miss."""
    rendering = rendering_functions_of(config, {str(item.path) for item in items})
    for item in items:
        function = getattr(item, "originalname", item.name)
        if "engine" in getattr(item, "fixturenames", ()) or function in rendering[str(item.path)]:
            item.add_marker(pytest.mark.render)
        for backend in ("osl", "eevee"):  # test_osl_matches_numpy, test_x[eevee], test_y[osl-cycles]
            if backend in item.name.lower():
                item.add_marker(backend)


def needs_blender(item):
    """False for a test marked ``numpy``, unless a nearer ``blender`` mark says otherwise or the
    test renders."""
    nearest = next((m.name for m in item.iter_markers() if m.name in ("numpy", "blender", "render")), "blender")
    return nearest != "numpy"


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
    """What the test rendered that its markers do not declare, as sentences: a render without
    the render marker always; one with EEVEE or OSL when this run's -m leaves those out."""
    renders = [line.split() for line in probe.read_text().splitlines() if line]
    did = {"render"} if renders else set()
    did |= {"eevee" for engine, _ in renders if engine.startswith("BLENDER_EEVEE")}
    did |= {"osl" for _, osl in renders if osl == "1"}
    marked = {mark.name for mark in item.iter_markers()}
    problems = [f"it rendered {len(renders)} time(s): mark it render"] if "render" in did - marked else []
    markexpr = item.config.option.markexpr
    if markexpr:
        selects = Expression.compile(markexpr).evaluate
        problems += [f"it rendered with {name}, which -m {markexpr!r} leaves out: mark it {name}"
                     for name in sorted(did - marked - {"render"})
                     if not selects(lambda mark, **_: mark in marked | {name})]
    return problems


def rna_values(struct, skip=frozenset(), _seen=None):
    """A struct's readable properties as nested dicts, lists and tuples, data-blocks by name, to
    compare two states of Blender; ``skip``: property names left out wherever they occur."""
    seen = set() if _seen is None else _seen
    key = (struct.as_pointer(), type(struct).__name__)
    if key in seen:
        return "<seen>"
    seen.add(key)

    def plain(value):
        if isinstance(value, bpy.types.ID):
            return ("ID", value.name)
        if isinstance(value, bpy.types.bpy_struct):
            return rna_values(value, skip, seen)
        if hasattr(value, "__len__") and not isinstance(value, str):
            return [plain(item) for item in value]
        return value

    values = {}
    with warnings.catch_warnings():  # deprecated properties are read too
        warnings.simplefilter("ignore", DeprecationWarning)
        for prop in struct.bl_rna.properties:
            if prop.identifier == "rna_type" or prop.identifier in skip:
                continue
            try:
                values[prop.identifier] = plain(getattr(struct, prop.identifier))
            except (AttributeError, RuntimeError, TypeError):  # a property that is not readable here
                continue
    return values


# is_dirty flips with every change; an add-on's preferences read bl_idname as stray bytes (its
# module names it); themes, UI styles and the asset library being edited in the Preferences
# editor (which 5.3 moves when a library is added or removed) are the interface, which nothing
# headless reads; of the studio lights (read from files, most of the walk) the names.
PREFERENCES_LEFT_OUT = frozenset({"is_dirty", "bl_idname", "themes", "ui_styles", "active_asset_library",
                                  "studio_lights"})


def preferences_state():
    preferences = bpy.context.preferences
    return rna_values(preferences, PREFERENCES_LEFT_OUT), [light.name for light in preferences.studio_lights]


def full_reset():
    """Blender's factory reset (see the module docstring), remembering the factory preferences."""
    from bumpkit import render

    scene = render.reset()
    full_reset.factory_preferences = preferences_state()
    return scene


def quick_reset():
    """The factory startup file as an empty file, without touching preferences or add-ons."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


def reset_for(item):
    """The empty file ``item`` starts from: the full reset for a test that renders, after a test
    that changed the preferences, and the first time; the quick one otherwise."""
    factory = getattr(full_reset, "factory_preferences", None)
    if "render" in item.keywords or factory is None or preferences_state() != factory:
        return full_reset()
    return quick_reset()


@pytest.fixture(autouse=True)
def fresh_file(request):
    """An empty file before every test that needs Blender, so no test sees another's data;
    afterwards, the check that the test's markers declare what it rendered."""
    probe = request.config._bumpkit_render_probe
    probe.write_text("")
    if needs_blender(request.node):
        yield reset_for(request.node)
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


def bumpkit_cli(*args):
    """``python -m bumpkit ARGS`` run in this process (no child's start-up), as a
    CompletedProcess: the exit status (argparse's exits too), stdout and stderr."""
    from bumpkit.addon import cli

    argv = [str(arg) for arg in args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exit_:  # --help and usage errors
            status = exit_.code if isinstance(exit_.code, int) else 1
    return subprocess.CompletedProcess(["bumpkit", *argv], status, out.getvalue(), err.getvalue())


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
