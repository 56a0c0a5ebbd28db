# SPDX-License-Identifier: GPL-3.0-or-later
"""Repeat Zones against the unrolled stages and samples (``bumpkit bench repeat``).

Each case of ``CASES``, built both ways (Blender 5.0+), one row each: "linear search", the POM
group of ``bench build`` (secant refinement, 4-neighbour normals, the demo height) at its steps
(``pom.ensure(repeat_zone=…)``); "shadows", the same with self-shadow samples, whose factor
darkens the base colour; "brick wall heaviest", the sidebar's brick wall at ``BRICK_HEAVY``
(``bench cost``'s heaviest, applied as the sidebar does; "unrolled" as it builds before 5.0):

- ``seconds``: the build from nothing (the demo height kept), ``rebuild_seconds`` the build after
  Max Steps changed from half the count; medians of ``BUILDS`` (the brick wall: the apply from a
  new file, no rebuild);
- ``nodes`` (what a render compiles: Cycles unrolls the zone) and ``built_nodes`` (stored);
- ``cycles_seconds`` and ``cycles_cpu_seconds``: Cycles CPU, a plane at 50° under a sun, the
  traced UV as base colour and the traced normal, ``RESOLUTION`` px at ``SAMPLES`` samples, best
  of ``RENDERS`` renders taken in turns with the other layout (the zone row has the ratio to
  the unrolled one, ``cycles_ratio`` and ``cycles_cpu_ratio``); ``cycles_compile_seconds`` the
  same at ``COMPILE_RESOLUTION`` and one sample (mostly Cycles syncing and compiling the shader);
  ``image_difference``: the largest difference of the zone's image from the unrolled one's;
- ``eevee_seconds``: EEVEE's first render at ``EEVEE_RESOLUTION`` px with Mesa's shader cache off
  (``MESA_SHADER_CACHE_DISABLE``), after the engine rendered a trivial material: mostly the
  shader's compilation; every case a new material in one process.

Rebuild rows (``REBUILDS``, ``bench build``'s generator rows): the sidebar's rebuild after one
option change, unrolled and with zones.

Each Blender runs in processes of its own: this one's Python, then those listed in the
environment variable ``BUMPKIT_REPEAT_PYTHONS`` (interpreters with another bpy, separated by the
path separator), so one report holds 5.0 and 5.3 side by side.
"""

import contextlib
import json
import os
import subprocess
import sys

from . import figure, markdown_table

ERROR_METRIC = "built_nodes"
RESOLUTION = (256, 256)
BRICK = "brick wall heaviest"
BRICK_HEAVY = {"Tracing": "STEPS", "Max Steps": 64, "Min Steps": 16, "Shadow Steps": 12}  # bench cost's
# (variant, Max Steps, shadow steps): the search alone, with self-shadow, the heaviest brick wall
CASES = (("linear search", 32, 0), ("linear search", 64, 0), ("linear search", 128, 0),
         ("shadows", 32, 16), ("shadows", 32, 64), (BRICK, 64, 12))
QUICK_CASES = (("linear search", 16, 0), ("shadows", 16, 8), (BRICK, 16, 4))
# (generator, option, new value, settings before), as bench build's generator rows
REBUILDS = (("brick_wall", "Shadow Steps", 64, {}),
            ("brick_wall", "Shadow Steps", 12, {key: BRICK_HEAVY[key] for key in ("Tracing", "Max Steps", "Min Steps")}),
            ("parallax", "Shadows", True, {}))
QUICK_REBUILDS = REBUILDS[:1]
LAYOUTS = ("unrolled", "zone")
SAMPLES = 4
RENDERS = 3
BUILDS = 3
COMPILE_RESOLUTION = (8, 8)
EEVEE_RESOLUTION = (64, 64)
VIEW_DEG = 50.0
LIGHT = (0.3, 0.4, -0.85)  # the sun's direction
PYTHONS_VARIABLE = "BUMPKIT_REPEAT_PYTHONS"


def _options():
    from .build import POM_OPTIONS

    return POM_OPTIONS


def _scene(resolution):
    from .. import render

    render.reset()
    plane = render.uv_plane(2.0, name="Plane")
    render.sun(LIGHT, strength=3.0)
    render.world_color((0.05, 0.06, 0.08))
    render.camera_perspective(VIEW_DEG, distance=3.2, fov_deg=40.0)
    render.configure(engine="cycles", samples=SAMPLES, resolution=resolution)
    return plane


def _key(case, layout):
    variant, steps, shadow_steps = case
    return f"{variant} {steps} {shadow_steps} {layout}"


@contextlib.contextmanager
def _as_built(layout):
    """A context in which the sidebar builds ``layout``: "unrolled" as Blender before 5.0 does."""
    from ...addon import compat

    zones = compat.shader_repeat_zones
    if layout == "unrolled":
        compat.shader_repeat_zones = lambda: False
    try:
        yield
    finally:
        compat.shader_repeat_zones = zones


def _brick_material(case, layout, plane):
    """The sidebar's brick wall of ``case`` (a new material) on ``plane``, built as ``layout``."""
    from .. import generators as gen

    _, steps, shadow_steps = case
    values = {**BRICK_HEAVY, "Max Steps": steps, "Min Steps": min(steps, BRICK_HEAVY["Min Steps"]),
              "Shadow Steps": shadow_steps}
    with _as_built(layout):
        material, problems = gen.apply([plane], "brick_wall", values, backend="NODES", new=True)
    if problems or material.bumpkit.problem:
        raise RuntimeError(f"brick wall: {problems or material.bumpkit.problem}")
    return material


def _material(case, layout, plane, name):
    """The case's material: Principled BSDF with the traced UV (times the shadow factor) as base
    colour and the traced normal; the brick wall's own material."""
    from ...addon import compat
    from ...node_groups import pom

    if case[0] == BRICK:
        return _brick_material(case, layout, plane)
    material = compat.new_material(name)
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    tracer = pom.node(tree, _group(case, layout, f"POM {name}"))
    tracer.inputs["Depth"].default_value = 0.08
    color = tracer.outputs["UV"]
    if case[2]:
        tracer.inputs["Light Direction"].default_value = tuple(-x for x in LIGHT)
        shade = tree.nodes.new("ShaderNodeVectorMath")
        shade.operation = "SCALE"
        tree.links.new(color, shade.inputs[0])
        tree.links.new(tracer.outputs["Shadow"], shade.inputs["Scale"])
        color = shade.outputs["Vector"]
    tree.links.new(color, bsdf.inputs["Base Color"])
    tree.links.new(tracer.outputs["Normal"], bsdf.inputs["Normal"])
    return material


def _group(case, layout, name=None, steps=None):
    from ...node_groups import pom

    _, max_steps, shadow_steps = case
    return pom.ensure(pom.demo_height_group(), name=name, max_steps=steps or max_steps, shadow_steps=shadow_steps,
                      repeat_zone=layout == "zone", **_options())


def _build_figures(case, layout):
    """Cold build and rebuild seconds (medians), nodes compiled and stored."""
    import time

    import bpy

    from .. import render
    from ...node_groups import pom
    from .build import _median, node_figures

    if case[0] == BRICK:
        render.reset()
        plane = render.uv_plane(2.0)
        start = time.perf_counter()
        material = _brick_material(case, layout, plane)
        seconds = time.perf_counter() - start
        nodes, built = node_figures(material.node_tree)
        render.reset()
        return {"nodes": nodes, "built_nodes": built}, seconds
    keep = {pom.demo_height_group().name}
    cold, warm = [], []
    for _ in range(BUILDS):
        for group in [g for g in bpy.data.node_groups if g.name not in keep]:
            bpy.data.node_groups.remove(group)
        start = time.perf_counter()
        group = _group(case, layout)
        cold.append(time.perf_counter() - start)
        _group(case, layout, steps=max(1, case[1] // 2))
        start = time.perf_counter()
        group = _group(case, layout)
        warm.append(time.perf_counter() - start)
    nodes, built = node_figures(group, skip=keep)
    return {"nodes": nodes, "built_nodes": built, "rebuild_seconds": _median(warm)}, _median(cold)


def rebuild_worker(changes):
    """``bench build``'s generator rows of ``changes`` built as each layout, the layouts in turns
    (so both see the same load of a shared machine): {"i layout": median seconds of ``BUILDS``}."""
    from .build import _median, generator_rows

    seconds = {}
    for _ in range(BUILDS):
        for layout in LAYOUTS:
            with _as_built(layout):
                for i, r in enumerate(generator_rows(changes, repeat=1)):
                    seconds.setdefault(f"{i} {layout}", []).append(r["seconds"])
    return {key: _median(values) for key, values in seconds.items()}


def cycles_worker(cases):
    """Build and Cycles figures of every case and layout: {key: (metrics, seconds)}."""
    import time

    import bumpkit
    import numpy as np

    from .. import render

    results = {}
    bumpkit.register()  # the sidebar's materials
    for case in map(tuple, cases):
        built = {layout: _build_figures(case, layout) for layout in LAYOUTS}
        plane = _scene(RESOLUTION)
        materials = {layout: _material(case, layout, plane, layout) for layout in LAYOUTS}
        (walls, cpus, compiles), images = ({layout: [] for layout in LAYOUTS} for _ in range(3)), {}

        def once(layout, resolution, samples):
            """(wall seconds, CPU seconds of every thread) of one render, and its image."""
            plane.data.materials.clear()
            plane.data.materials.append(materials[layout])
            start, start_cpu = time.perf_counter(), time.process_time()
            result = render.render(exact=False, resolution=resolution, samples=samples)
            return time.perf_counter() - start, time.process_time() - start_cpu, result.combined

        for layout in LAYOUTS:
            once(layout, COMPILE_RESOLUTION, 1)  # warm-up: kernels loaded, geometry prepared
        for _ in range(RENDERS):
            for layout in LAYOUTS:  # in turns, so both see the same load of a shared machine
                wall, cpu, images[layout] = once(layout, RESOLUTION, SAMPLES)
                walls[layout].append(wall)
                cpus[layout].append(cpu)
                compiles[layout].append(once(layout, COMPILE_RESOLUTION, 1)[0])
        best = {layout: (min(walls[layout]), min(cpus[layout]), min(compiles[layout])) for layout in LAYOUTS}
        for layout in LAYOUTS:
            wall, cpu, compile_seconds = best[layout]
            metrics, seconds = built[layout]
            metrics = {**metrics, "cycles_seconds": wall, "cycles_cpu_seconds": cpu,
                       "cycles_compile_seconds": compile_seconds}
            if layout == "zone":
                unrolled = best["unrolled"]
                metrics.update(cycles_ratio=wall / unrolled[0], cycles_cpu_ratio=cpu / unrolled[1],
                               cycles_compile_ratio=compile_seconds / unrolled[2],
                               image_difference=float(np.abs(images["zone"] - images["unrolled"]).max()))
            results[_key(case, layout)] = (metrics, seconds)
    bumpkit.unregister()
    return results


def eevee_worker(cases):
    """EEVEE's first render of every case and layout after a trivial material: {key: seconds}."""
    import time

    import bumpkit

    from .. import render

    from ...addon import compat

    bumpkit.register()
    plane = _scene(EEVEE_RESOLUTION)
    warm = compat.new_material("Warm-up")
    plane.data.materials.append(warm)
    render.render(engine="eevee", resolution=EEVEE_RESOLUTION, samples=1, exact=False)
    seconds = {}
    for case in map(tuple, cases):
        for layout in reversed(LAYOUTS):
            plane.data.materials.clear()
            material = _material(case, layout, plane, _key(case, layout))
            plane.data.materials.clear()
            plane.data.materials.append(material)
            start = time.perf_counter()
            render.render(engine="eevee", resolution=EEVEE_RESOLUTION, samples=1, exact=False)
            seconds[_key(case, layout)] = time.perf_counter() - start
            print(f"repeat: {_key(case, layout)} (eevee) {seconds[_key(case, layout)]:.2f} s", file=sys.stderr,
                  flush=True)
    bumpkit.unregister()
    return seconds


WORKERS = {"cycles": cycles_worker, "eevee": eevee_worker, "rebuild": rebuild_worker}


def worker_main():
    """Entry of a worker process: argv[1] is JSON {"engine", "jobs"}."""
    import bpy

    job = json.loads(sys.argv[1])
    result = {"blender": bpy.app.version_string, "results": WORKERS[job["engine"]](job["jobs"])}
    print("BUMPKIT_REPEAT " + json.dumps(result), flush=True)


def run_worker(python, engine, jobs, timeout=7200):
    from ..render.batch import _BOOT

    env = dict(os.environ, EGL_PLATFORM="surfaceless", MESA_SHADER_CACHE_DISABLE="true")
    code = _BOOT + "from bumpkit.addon.bench.repeat import worker_main\nworker_main()\n" \
        "from bumpkit.addon.compat import exit_bpy_module\nexit_bpy_module(0)\n"
    done = subprocess.run([python, "-c", code, json.dumps({"engine": engine, "jobs": list(jobs)})],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, timeout=timeout)
    for line in done.stdout.splitlines():
        if line.startswith("BUMPKIT_REPEAT "):
            return json.loads(line[len("BUMPKIT_REPEAT "):])
    last = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
    raise RuntimeError(f"bench repeat ({engine}, {python}) failed: {last}")


def pythons():
    """This interpreter, then those of ``BUMPKIT_REPEAT_PYTHONS``."""
    extra = [path for path in os.environ.get(PYTHONS_VARIABLE, "").split(os.pathsep) if path]
    return [sys.executable, *extra]


def rows(quick):
    from . import row

    cases, changes = (QUICK_CASES, QUICK_REBUILDS) if quick else (CASES, REBUILDS)
    for python in pythons():
        cycles = run_worker(python, "cycles", cases)
        eevee = run_worker(python, "eevee", cases)
        rebuilds = run_worker(python, "rebuild", changes)
        for case in cases:
            variant, steps, shadow_steps = case
            for layout in LAYOUTS:
                metrics, seconds = cycles["results"][_key(case, layout)]
                metrics = {**metrics, "eevee_seconds": eevee["results"][_key(case, layout)]}
                if layout == "zone":
                    metrics["eevee_ratio"] = metrics["eevee_seconds"] / eevee["results"][_key(case, "unrolled")]
                options = BRICK_HEAVY if variant == BRICK else _options()
                yield row("nodes", f"{variant} {layout}", {"blender": cycles["blender"], "steps": steps,
                                                           "shadow_steps": shadow_steps, **options}, metrics, seconds)
        for i, (key, option, value, before) in enumerate(changes):
            for layout in LAYOUTS:
                seconds = rebuilds["results"][f"{i} {layout}"]
                ratio = {"rebuild_ratio": seconds / rebuilds["results"][f"{i} unrolled"]} if layout == "zone" else {}
                yield row("nodes", f"rebuild {layout}", {"blender": rebuilds["blender"], "generator": key,
                                                         "option": option, "value": value, "settings": before},
                          ratio, seconds)


def _layout_rows(report):
    return [r for r in report["rows"] if not r["variant"].startswith("rebuild")]


def readme_tables(report):
    """{"layouts": the zones against the unrolled stages and samples, per Blender and case;
    "rebuilds": the sidebar's rebuilds after an option change, both ways}."""
    from .build import _change

    lines = []
    for r in _layout_rows(report):
        m, p = r["metrics"], r["params"]
        zone = r["variant"].endswith("zone")

        def ratio(name):
            return f" ({m[name]:.2f}×)" if zone else ""

        rebuild = f' / {figure(m["rebuild_seconds"])}' if "rebuild_seconds" in m else ""
        lines.append([p["blender"], r["variant"].rsplit(" ", 1)[0], str(p["steps"]), str(p.get("shadow_steps", 0)),
                      "zone" if zone else "unrolled", f'{figure(r["seconds"])}{rebuild}', str(m["built_nodes"]),
                      str(m["nodes"]), f'{figure(m["cycles_seconds"])}{ratio("cycles_ratio")}',
                      f'{figure(m["cycles_cpu_seconds"])}{ratio("cycles_cpu_ratio")}',
                      f'{figure(m["cycles_compile_seconds"])}{ratio("cycles_compile_ratio")}',
                      f'{figure(m["eevee_seconds"])}{ratio("eevee_ratio")}',
                      figure(m["image_difference"]) if zone else "–"])
    header = ["Blender", "case", "steps", "shadow steps", "built", "build / rebuild s", "nodes stored",
              "nodes compiled", f"Cycles {RESOLUTION[0]}² s", "Cycles CPU s", f"Cycles {COMPILE_RESOLUTION[0]}² s",
              "EEVEE first render s", "image difference"]
    rebuilds = {}
    for r in report["rows"]:
        if r["variant"].startswith("rebuild"):
            p = r["params"]
            change = _change({"variant": p["generator"].replace("_", " "),
                              "params": {**p, "from": 0 if p["option"] == "Shadow Steps" else False}})
            rebuilds.setdefault((p["blender"], change), {})[r["variant"].split()[-1]] = r
    rebuild_lines = [[blender, change, figure(both["unrolled"]["seconds"]),
                      f'{figure(both["zone"]["seconds"])} ({both["zone"]["metrics"]["rebuild_ratio"]:.2f}×)']
                     for (blender, change), both in rebuilds.items()]
    return {"layouts": markdown_table(header, lines),
            "rebuilds": markdown_table(["Blender", "rebuild", "unrolled s", "zones s"], rebuild_lines)}


def plot(report, png):
    """EEVEE's first render and Cycles' CPU time against the step count, a line per Blender and
    layout; ``None`` without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    from ..files import atomic_output

    figure, axes = plt.subplots(1, 2, figsize=(10, 4), dpi=100)
    lines = {}
    for r in _layout_rows(report):
        if r["variant"].startswith("linear search"):  # the step counts' lines
            lines.setdefault((r["params"]["blender"], r["variant"]), []).append(r)
    for (blender, variant), rows_ in sorted(lines.items()):
        steps = [r["params"]["steps"] for r in rows_]
        style = "-o" if variant.endswith("zone") else "--s"
        for ax, metric in zip(axes, ("eevee_seconds", "cycles_cpu_seconds")):
            ax.plot(steps, [r["metrics"][metric] for r in rows_], style, label=f"{blender} {variant}")
    for ax, title in zip(axes, ("EEVEE first render (s)", f"Cycles CPU time, {RESOLUTION[0]}² (s)")):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("Max Steps")
        ax.set_title(title, fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    quick = " (quick)" if report["quick"] else ""
    figure.suptitle(f"repeat{quick}: the linear search as a Repeat Zone against unrolled stages\n{report['machine']}",
                    fontsize=9)
    figure.tight_layout()
    with atomic_output(png) as tmp:
        figure.savefig(tmp, format="png")
    plt.close(figure)
    return png
