# SPDX-License-Identifier: GPL-3.0-or-later
"""The linear search as a Repeat Zone against its unrolled stages (``bumpkit bench repeat``).

The POM group of ``bench build`` (secant refinement, 4-neighbour normals, the demo height) at
``STEPS`` stages, built both ways (``pom.ensure(repeat_zone=…)``, Blender 5.0+), one row each:

- ``seconds``: the build from nothing (the demo height kept), ``rebuild_seconds`` the build after
  Max Steps changed from half the count; medians of ``BUILDS``;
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

Each Blender runs in processes of its own: this one's Python, then those listed in the
environment variable ``BUMPKIT_REPEAT_PYTHONS`` (interpreters with another bpy, separated by the
path separator), so one report holds 5.0 and 5.3 side by side.
"""

import json
import os
import subprocess
import sys

from . import figure, markdown_table

ERROR_METRIC = "built_nodes"
RESOLUTION = (256, 256)
STEPS = (32, 64, 128)
QUICK_STEPS = (16,)
LAYOUTS = ("unrolled", "zone")
SAMPLES = 4
RENDERS = 3
BUILDS = 3
COMPILE_RESOLUTION = (8, 8)
EEVEE_RESOLUTION = (64, 64)
VIEW_DEG = 50.0
PYTHONS_VARIABLE = "BUMPKIT_REPEAT_PYTHONS"


def _options():
    from .build import POM_OPTIONS

    return POM_OPTIONS


def _scene(resolution):
    from .. import render

    render.reset()
    plane = render.uv_plane(2.0, name="Plane")
    render.sun((0.3, 0.4, -0.85), strength=3.0)
    render.world_color((0.05, 0.06, 0.08))
    render.camera_perspective(VIEW_DEG, distance=3.2, fov_deg=40.0)
    render.configure(engine="cycles", samples=SAMPLES, resolution=resolution)
    return plane


def _material(group, name):
    """Principled BSDF with the traced UV as base colour and the traced normal."""
    from ...addon import compat
    from ...node_groups import pom

    material = compat.new_material(name)
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    tracer = pom.node(tree, group)
    tracer.inputs["Depth"].default_value = 0.08
    tree.links.new(tracer.outputs["UV"], bsdf.inputs["Base Color"])
    tree.links.new(tracer.outputs["Normal"], bsdf.inputs["Normal"])
    return material


def _group(steps, layout, name=None):
    from ...node_groups import pom

    return pom.ensure(pom.demo_height_group(), name=name, max_steps=steps, repeat_zone=layout == "zone",
                      **_options())


def _build_figures(steps, layout):
    """Cold build and rebuild seconds (medians), nodes compiled and stored."""
    import time

    import bpy

    from ...node_groups import pom
    from .build import _median, node_figures

    keep = {pom.demo_height_group().name}
    cold, warm = [], []
    for _ in range(BUILDS):
        for group in [g for g in bpy.data.node_groups if g.name not in keep]:
            bpy.data.node_groups.remove(group)
        start = time.perf_counter()
        group = _group(steps, layout)
        cold.append(time.perf_counter() - start)
        _group(max(1, steps // 2), layout)
        start = time.perf_counter()
        group = _group(steps, layout)
        warm.append(time.perf_counter() - start)
    nodes, built = node_figures(group, skip=keep)
    return {"nodes": nodes, "built_nodes": built, "rebuild_seconds": _median(warm)}, _median(cold)


def cycles_worker(steps_list):
    """Build and Cycles figures of every step count and layout: {"steps layout": (metrics, seconds)}."""
    import time

    import numpy as np

    from .. import render

    results = {}
    for steps in steps_list:
        built = {layout: _build_figures(steps, layout) for layout in LAYOUTS}
        plane = _scene(RESOLUTION)
        materials = {layout: _material(_group(steps, layout, f"POM {layout}"), layout) for layout in LAYOUTS}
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
            results[f"{steps} {layout}"] = (metrics, seconds)
    return results


def eevee_worker(steps_list):
    """EEVEE's first render of every step count and layout after a trivial material: {"steps layout": seconds}."""
    import time

    from .. import render

    from ...addon import compat

    plane = _scene(EEVEE_RESOLUTION)
    warm = compat.new_material("Warm-up")
    plane.data.materials.append(warm)
    render.render(engine="eevee", resolution=EEVEE_RESOLUTION, samples=1, exact=False)
    seconds = {}
    for steps in steps_list:
        for layout in reversed(LAYOUTS):
            material = _material(_group(steps, layout, f"POM {steps} {layout}"), f"{steps} {layout}")
            plane.data.materials.clear()
            plane.data.materials.append(material)
            start = time.perf_counter()
            render.render(engine="eevee", resolution=EEVEE_RESOLUTION, samples=1, exact=False)
            seconds[f"{steps} {layout}"] = time.perf_counter() - start
            print(f"repeat: {steps} {layout} (eevee) {seconds[f'{steps} {layout}']:.2f} s", file=sys.stderr,
                  flush=True)
    return seconds


def worker_main():
    """Entry of a worker process: argv[1] is JSON {"engine", "steps"}."""
    import bpy

    job = json.loads(sys.argv[1])
    worker = eevee_worker if job["engine"] == "eevee" else cycles_worker
    result = {"blender": bpy.app.version_string, "results": worker(job["steps"])}
    print("BUMPKIT_REPEAT " + json.dumps(result), flush=True)


def run_worker(python, engine, steps_list, timeout=7200):
    from ..render.batch import _BOOT

    env = dict(os.environ, EGL_PLATFORM="surfaceless", MESA_SHADER_CACHE_DISABLE="true")
    code = _BOOT + "from bumpkit.addon.bench.repeat import worker_main\nworker_main()\n" \
        "from bumpkit.addon.compat import exit_bpy_module\nexit_bpy_module(0)\n"
    done = subprocess.run([python, "-c", code, json.dumps({"engine": engine, "steps": list(steps_list)})],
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

    steps_list = QUICK_STEPS if quick else STEPS
    for python in pythons():
        cycles = run_worker(python, "cycles", steps_list)
        eevee = run_worker(python, "eevee", steps_list)
        for steps in steps_list:
            for layout in LAYOUTS:
                key = f"{steps} {layout}"
                metrics, seconds = cycles["results"][key]
                metrics = {**metrics, "eevee_seconds": eevee["results"][key]}
                if layout == "zone":
                    metrics["eevee_ratio"] = eevee["results"][key] / eevee["results"][f"{steps} unrolled"]
                yield row("nodes", f"linear search {layout}", {"blender": cycles["blender"], "steps": steps,
                                                               **_options()}, metrics, seconds)


def readme_tables(report):
    """{"layouts": the zone against the unrolled stages, per Blender and step count}."""
    lines = []
    for r in report["rows"]:
        m, p = r["metrics"], r["params"]
        zone = r["variant"].endswith("zone")

        def ratio(name):
            return f" ({m[name]:.2f}×)" if zone else ""

        lines.append([p["blender"], str(p["steps"]), "zone" if zone else "unrolled",
                      f'{figure(r["seconds"])} / {figure(m["rebuild_seconds"])}', str(m["built_nodes"]),
                      str(m["nodes"]), f'{figure(m["cycles_seconds"])}{ratio("cycles_ratio")}',
                      f'{figure(m["cycles_cpu_seconds"])}{ratio("cycles_cpu_ratio")}',
                      f'{figure(m["cycles_compile_seconds"])}{ratio("cycles_compile_ratio")}',
                      f'{figure(m["eevee_seconds"])}{ratio("eevee_ratio")}',
                      figure(m["image_difference"]) if zone else "–"])
    header = ["Blender", "steps", "stages", "build / rebuild s", "nodes stored", "nodes compiled",
              f"Cycles {RESOLUTION[0]}² s", "Cycles CPU s", f"Cycles {COMPILE_RESOLUTION[0]}² s",
              "EEVEE first render s", "image difference"]
    return {"layouts": markdown_table(header, lines)}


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
    for r in report["rows"]:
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
