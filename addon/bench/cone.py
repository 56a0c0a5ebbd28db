# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the cone search against the linear one at equal time (``bumpkit bench cone``).

The scenes of the tracing bench (:mod:`.pom`: a plane of one relief image under an orthographic
camera at a real angle, the exact bilinear cast as the truth, errors in texels), at a larger
pixel budget (``RESOLUTION``, 256² pixels) so that a render's fixed cost does not hide the
tracing: the POM node group in Cycles with 32 linear steps + secant against the cone search
(conservative and relaxed cone maps of :mod:`..core.cone`, ``KINDS``) at ``CONE_STAGES`` stages +
secant with Min Steps a quarter of them, and at ``FIXED_STAGES`` with Min Steps equal to the
stages (the step Δ, and with it the least drop, then fine at every view), every render timed as the
best of ``REPEAT`` renders in rounds after a warm-up round, next to the plane emitting its plain UV
(the render's cost without tracing). Reliefs ``fbm256``, ``fbm1024``, ``brick``, ``walls`` at
45°, 70° and 85°.

``readme_tables``: per scene and cone kind, the fewest cone stages whose p95 and p99 are at most
linear's, and their render time over linear's.
"""

import time

from . import markdown_table, row
from .pom import (PLANE, REFINEMENTS, _clear_scene, camera_rays, cast_bilinear, framed_camera, metrics,
                  node_material, relief_named, DEPTH)

ERROR_METRIC = "uv_error_texels_p99"
RESOLUTION = (256, 256)
LINEAR = (32, "linear", None, 8)
CONE_STAGES = (8, 12, 16, 24, 32)  # Min Steps a quarter of them, as linear's 8 of 32
FIXED_STAGES = (8, 10, 12)  # Min Steps = Max Steps: Δ and the least drop the same at every view
KINDS = ("conservative", "relaxed")
RELIEFS = ("fbm256", "fbm1024", "brick", "walls")
VIEWS = (45.0, 70.0, 85.0)
REPEAT = 5


def min_steps(steps):
    """The Min Steps of the variants by default: a quarter of the stages."""
    return max(1, steps // 4)


def variant_name(steps, search, kind=None, least=None, stops=(), refinement="secant", cone_skip=False):
    prefix = {None: "", "conservative": "cone ", "relaxed": "relaxed cone "}[kind if search == "cone" else None]
    fixed = f" min {least}" if least not in (None, min_steps(steps)) else ""
    early = f" early-out {','.join(map(str, stops))}" if stops else ""
    skip = "" if not cone_skip else " cone skip" if cone_skip == 1 else f" cone skip {cone_skip:d} steps"
    return f"{prefix}{steps}+{refinement}{fixed}{early}{skip}"


def traced_image(relief, search, kind):
    """The image a tracer of ``search`` reads: the relief's cone map of ``kind`` for the cone search,
    else its height."""
    return relief.blender_cone_map(kind) if search == "cone" else relief.blender_height()


def _plain_uv(plane):
    """The plane emitting its surface UV: a render's cost without any tracing."""
    from .. import render

    material, tree, emission = render.emission_material("plain UV", obj=plane)
    uv = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uv.outputs["UV"], emission.inputs["Color"])
    return material


def scene_rows(name, view, variants, *, pixels, repeat, fixed_resolution=None):
    """The exact truth, a plain-UV row and one node-group row per (steps, search, cone kind) of one
    orthographic scene. The renders are timed in rounds (every variant once a round, the first
    round a warm-up), so that a load on the machine weighs on all of them alike; best of ``repeat``.
    The least CPU time of the process (every render thread's) goes into ``cpu_seconds``: on a
    shared machine it varies less than the wall time. ``fixed_resolution`` (W, H): each round also
    renders every variant that small, its best times in ``fixed_seconds`` and ``fixed_cpu_seconds``:
    what a render costs besides its pixels (Cycles compiling the shader, the scene's sync, writing
    the file)."""
    import bpy

    from .. import render

    relief = relief_named(name)
    _clear_scene()
    plane = render.uv_plane(size=PLANE, name="Relief")
    camera, resolution = framed_camera("ortho", view, pixels)
    bpy.context.view_layer.update()
    scene = {"relief": name, "camera": "ortho", "view_deg": view, "texels": relief.texels,
             "resolution": list(resolution)}
    origins, directions = camera_rays(camera, *resolution)
    start = time.perf_counter()
    uv, hit = cast_bilinear(relief.image, origins, directions, depth=DEPTH)
    truth = (uv, hit.astype("float32"))
    yield row("truth", "exact", scene, {"nan_pixels": 0}, time.perf_counter() - start)
    edges = relief.edges()
    built = [("plain UV", None, _plain_uv(plane), {})]
    for steps, search, kind, least, *more in variants:  # more: stops, a refinement other than secant, cone skip
        stops, refinement = (tuple(more[0]) if more else ()), (more[1] if len(more) > 1 else "secant")
        cone_skip = int(more[2]) if len(more) > 2 else 0  # its cone steps
        height = traced_image(relief, search, kind)
        start = time.perf_counter()
        group = node_material(plane, height, steps, refinement, search=search, min_steps=least, stops=stops,
                              cone_skip=relief.blender_cone_ratios(kind) if cone_skip else None,
                              cone_skip_steps=max(cone_skip, 1))
        params = {"steps": steps, "min_steps": least, "refinement": refinement,
                  "refine_steps": REFINEMENTS[refinement], "search": search,
                  "build_seconds": time.perf_counter() - start, "group": group.name}
        if search == "cone":
            params.update(cone_kind=kind, cone_bake_seconds=relief.cone_seconds)
        if stops:
            params.update(stops=list(stops))
        if cone_skip:
            params.update(cone_skip=True, cone_kind=kind, **({"cone_skip_steps": cone_skip} if cone_skip > 1 else {}))
        built.append((variant_name(steps, search, kind, least, stops, refinement, cone_skip), steps,
                      plane.active_material, params))
    best, last, fixed, best_cpu, fixed_cpu = {}, {}, {}, {}, {}
    for round_ in range(repeat + 1):
        for variant, _, material, _ in built:
            plane.data.materials.clear()
            plane.data.materials.append(material)
            start, cpu = time.perf_counter(), time.process_time()
            last[variant] = render.render(resolution=resolution)
            if round_:
                best[variant] = min(best.get(variant, float("inf")), time.perf_counter() - start)
                best_cpu[variant] = min(best_cpu.get(variant, float("inf")), time.process_time() - cpu)
            if fixed_resolution:
                start, cpu = time.perf_counter(), time.process_time()
                render.render(resolution=fixed_resolution)
                if round_:
                    fixed[variant] = min(fixed.get(variant, float("inf")), time.perf_counter() - start)
                    fixed_cpu[variant] = min(fixed_cpu.get(variant, float("inf")), time.process_time() - cpu)
    for variant, steps, _, params in built:
        params = {**params, "cpu_seconds": best_cpu[variant]}
        if fixed_resolution:
            params.update(fixed_seconds=fixed[variant], fixed_cpu_seconds=fixed_cpu[variant],
                          fixed_resolution=list(fixed_resolution))
        result = last[variant]
        measured = metrics(result.rgb[..., :2], result.alpha, *truth, texels=relief.texels, edges=edges)
        yield row("nodes", variant, {**scene, **params, "timing": f"best of {repeat}, in rounds"}, measured,
                  best[variant])


def rows(quick):
    pixels = 64 * 64 if quick else RESOLUTION[0] * RESOLUTION[1]
    grid = [("fbm256", 70.0)] if quick else [(name, view) for name in RELIEFS for view in VIEWS]
    variants = (LINEAR,) + tuple((steps, "cone", kind, least) for kind in KINDS
                                 for steps, least in ([(8, 2), (8, 8)] if quick else
                                                      [(n, min_steps(n)) for n in CONE_STAGES]
                                                      + [(n, n) for n in FIXED_STAGES]))
    from .. import render

    render.reset()
    for name, view in grid:
        yield from scene_rows(name, view, variants, pixels=pixels, repeat=1 if quick else REPEAT)


def _plotted(relief, view):
    def select(r):
        p = r["params"]
        return r["backend"] == "nodes" and p.get("relief") == relief and p.get("view_deg") == view

    return select


PLOTS = {f"-{name}": ("uv_error_texels_p99", f"{name}, orthographic, 70°, 256² px, node group", _plotted(name, 70.0))
         for name in RELIEFS}


def _kind(r):
    return r["params"].get("cone_kind", "conservative")  # rows from before the relaxed bake


def equal_error(report, kind="conservative"):
    """Per scene (relief, view): (linear row, the cheapest cone row of ``kind`` with p95 and p99
    at most linear's or None, every cone row of ``kind``, the plain UV's seconds)."""
    scenes = {}
    for r in report["rows"]:
        if r["backend"] == "nodes":
            scenes.setdefault((r["params"]["relief"], r["params"]["view_deg"]), []).append(r)
    out = {}
    for key, found in scenes.items():
        linear = next((r for r in found if r["params"].get("search") == "linear"), None)
        cones = sorted((r for r in found if r["params"].get("search") == "cone" and _kind(r) == kind),
                       key=lambda r: r["params"]["steps"])
        plain = next((r for r in found if r["variant"] == "plain UV"), None)
        if linear is None or not cones:
            continue
        m = linear["metrics"]
        matching = [r for r in cones if r["metrics"]["uv_error_texels_p95"] <= m["uv_error_texels_p95"]
                    and r["metrics"]["uv_error_texels_p99"] <= m["uv_error_texels_p99"]]
        out[key] = (linear, min(matching, key=lambda r: r["seconds"]) if matching else None, cones,
                    plain["seconds"] if plain else 0.0)
    return out


def readme_tables(report):
    """{"equal": the equal-error table} (README block ``bench:cone-equal``)."""
    from . import figure

    lines = []
    scenes = sorted((key, kind, found) for kind in KINDS for key, found in equal_error(report, kind).items())
    for (relief, view), kind, (linear, match, cones, plain) in scenes:
        m = linear["metrics"]
        shown = match or min(cones, key=lambda r: r["metrics"]["uv_error_texels_p99"])
        count = f'{shown["params"]["steps"]} (min {shown["params"]["min_steps"]})'
        stages = count if match else f"none (least p99: {count})"
        tracing = (shown["seconds"] - plain) / max(linear["seconds"] - plain, 1e-9)
        lines.append([relief, f"{view:g}°", kind, f'{figure(m["uv_error_texels_p95"])} / {figure(m["uv_error_texels_p99"])}',
                      f'{linear["seconds"]:.3g} ({plain:.3g})', stages,
                      f'{figure(shown["metrics"]["uv_error_texels_p95"])} / {figure(shown["metrics"]["uv_error_texels_p99"])}',
                      f'{shown["seconds"] / linear["seconds"]:.2f} ({tracing:.2f})'])
    header = ["relief", "view", "cones", "linear 32+secant p95 / p99", "linear s (plain UV s)", "cone stages (Min Steps) at ≤ p95 and p99",
              "cone p95 / p99", "cone s / linear s (less the plain UV s)"]
    return {"equal": markdown_table(header, lines)}
