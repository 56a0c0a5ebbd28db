# SPDX-License-Identifier: GPL-3.0-or-later
"""Practical cost of every sidebar generator next to Blender's own materials, in one scene.

The scene: a plane (UVs 0..1, ``SIZE`` scene units) seen at ``VIEW_DEG`` from its normal by an
orthographic camera that sees nothing but the plane, under a sun. Each case (a generator at its
defaults or at its heaviest sensible setting, a lever, a rival built from Blender's own nodes)
runs in a process of its own, so its memory and EEVEE's shader compilation start from nothing:

- ``cycles_ratio``: Cycles CPU render time, ``RESOLUTION`` px at ``SAMPLES`` samples, best of two
  after a warm-up, divided by that of a plain Principled BSDF on the same plane timed the same
  way right after it in the same process, so both see the same load of a shared machine
  (``seconds`` is the time itself); with ``--rounds N`` every case's process runs N times, all
  cases once a round in turn, and the ratios are the median over the rounds (``_min``, ``_max``:
  their range), the figure to compare two materials by on a shared machine;
- ``cycles_cpu_ratio``: the same renders' CPU time (every thread of the process, user and
  system), the steadier figure on a loaded machine, where other jobs stretch wall time;
- ``eevee_compile_ratio``: EEVEE's first render at ``EEVEE_RESOLUTION`` px with Mesa's shader
  cache off, after the engine has rendered a different trivial material, over Principled's;
- ``rebuild_seconds``: applying the case's options to a material built with other options
  (defaults ↔ heaviest), i.e. what an option change in the sidebar costs;
- ``nodes`` (every node of the material tree and of its groups, each group counted once) and
  ``nodes_expanded`` (each group counted once per use: what the shader compilers see);
- ``peak_rss_mb``: the process' peak resident memory after the renders, and ``extra_rss_mb``
  over the plain Principled process (displacement's diced geometry shows here);
- fidelity, for cases that trace or displace a known height: ``uv_error_texels_p95`` and
  ``_p99``, the error of the hit UV (per pixel centre, exact-mode render of the tracer's UV into
  an AOV) against a numpy truth on the same pixels — a linear search of ``TRUTH_STEPS`` steps and
  ``TRUTH_REFINE`` secant steps through the exact height — in texels of a ``TEXELS``² heightmap.

The bake lever's own error (``bake`` rows, numpy only): the largest height difference between the
bilinear read of the baked image and the procedural height, and the largest difference of the
traced hit UV with either height source at equal steps.
"""

import json
import math
import os
import subprocess
import sys
from statistics import median

import numpy as np

from . import row

ERROR_METRIC = "uv_error_texels_p95"
RESOLUTION = (256, 256)
QUICK_RESOLUTION = (96, 96)
SAMPLES = 16
EEVEE_RESOLUTION = (64, 64)
SIZE = 2.0
VIEW_DEG, AZIMUTH_DEG = 50.0, 30.0
SUN_DIRECTION = (-0.3, 0.5, -0.8)
TEXELS = 256
TRUTH_STEPS, TRUTH_REFINE = 256, 16  # the numpy tracer's limits
IMAGE_TEXELS = 512  # the heightmap image of the image rows
DICING_PX = 1.0

# the step tracer at its most (the exact tracer, Auto's choice at Bevel 0, reads no step count)
BRICK_HEAVY = {"Tracing": "STEPS", "Max Steps": 64, "Min Steps": 16, "Shadow Steps": 12}
# the flake group has the same nodes at any setting: its heaviest is the one whose shading varies
# most, a flake (a metallic mirror) in every cell, a quarter of the default size, steep tilts,
# under the clear coat (the SPS paint's Samples are not a flakes option)
FLAKES_HEAVY = {"Density": 1.0, "Flake Size": 0.0002, "Flake Roughness": 0.8, "Coat": 1.0}
# case name → how it is built; "generator" cases apply a sidebar generator with "values",
# "other" names the values a rebuild starts from (the setting the option change leaves).
CASES = {
    "principled": {"kind": "principled"},
    "brick_wall": {"kind": "generator", "key": "brick_wall", "values": {}, "other": BRICK_HEAVY,
                   "height": "brick"},
    "brick_wall heaviest": {"kind": "generator", "key": "brick_wall", "values": BRICK_HEAVY, "other": {},
                            "height": "brick"},
    "brick_wall baked 1024": {"kind": "generator", "key": "brick_wall", "values": {"Height": "1024"},
                              "other": {}, "height": "brick"},
    "brick_wall camera rays only": {"kind": "generator", "key": "brick_wall",
                                    "values": {"Camera Rays Only": True}, "other": {}, "height": "brick"},
    "parallax": {"kind": "generator", "key": "parallax", "values": {}, "other": {"Max Steps": 128},
                 "height": "demo"},
    "parallax procedural": {"kind": "generator", "key": "parallax", "values": {"Demo Height": "PROCEDURAL"},
                            "other": {}, "height": "demo"},
    "parallax heaviest": {"kind": "generator", "key": "parallax",
                          "values": {"Max Steps": 128, "Refinement": "secant", "Shadows": True}, "other": {},
                          "height": "demo"},
    "roughened": {"kind": "generator", "key": "roughened", "values": {}, "other": {"Max Steps": 64}},
    "roughened heaviest": {"kind": "generator", "key": "roughened",
                           "values": {"Max Steps": 64, "Patch Size": "33", "Refinement": "secant", "Shadows": True},
                           "other": {}},
    "brushed_metal": {"kind": "generator", "key": "brushed_metal", "values": {}, "other": {"Samples": "24"}},
    "brushed_metal heaviest": {"kind": "generator", "key": "brushed_metal", "values": {"Samples": "24"},
                               "other": {}},
    "micro_paint": {"kind": "generator", "key": "micro_paint", "values": {}, "other": FLAKES_HEAVY},
    "micro_paint heaviest": {"kind": "generator", "key": "micro_paint", "values": FLAKES_HEAVY, "other": {}},
    "pattern_2d": {"kind": "generator", "key": "pattern_2d", "values": {}, "other": {"Pattern": "sine_and_holes"}},
    "raytraced_pattern": {"kind": "generator", "key": "raytraced_pattern", "values": {},
                          "other": {"Shadows": True}},
    "raytraced_pattern heaviest": {"kind": "generator", "key": "raytraced_pattern", "values": {"Shadows": True},
                                   "other": {}},
    # the cone search lever, next to the same height searched linearly ("height_image": the
    # generator reads the image rows' heightmap)
    "parallax image": {"kind": "generator", "key": "parallax", "values": {}, "other": {"Max Steps": 128},
                       "height": "image", "height_image": True},
    "parallax image cone": {"kind": "generator", "key": "parallax", "values": {"Search": "cone"},
                            "other": {}, "height": "image", "height_image": True},
    "brick_wall baked 1024 cone": {"kind": "generator", "key": "brick_wall",
                                   "values": {"Height": "1024", "Search": "cone"}, "other": {}, "height": "brick"},
    "principled indirect": {"kind": "principled", "scene": "indirect"},
    "brick_wall indirect": {"kind": "generator", "key": "brick_wall", "values": {}, "other": {"Max Steps": 33},
                            "scene": "indirect"},
    "brick_wall camera rays only indirect": {"kind": "generator", "key": "brick_wall",
                                             "values": {"Camera Rays Only": True}, "other": {},
                                             "scene": "indirect"},
    "brick_wall as displacement": {"kind": "bumpkit_displacement", "height": "brick"},
    "Brick Texture displacement": {"kind": "brick_texture_displacement"},
    "brick_wall exact": {"kind": "generator", "key": "brick_wall", "values": {"Tracing": "EXACT"},
                         "other": {"Tracing": "STEPS"}, "height": "brick"},
    "brick_wall steps": {"kind": "generator", "key": "brick_wall", "values": {"Tracing": "STEPS"},
                         "other": {"Tracing": "EXACT"}, "height": "brick"},
    "image displacement": {"kind": "image_displacement", "height": "image"},
    "Principled anisotropic": {"kind": "anisotropic"},
    "Bump node": {"kind": "bump"},
}
QUICK_CASES = ("principled", "brick_wall", "brick_wall baked 1024", "Brick Texture displacement")
DISPLACEMENT_KINDS = ("bumpkit_displacement", "brick_texture_displacement", "image_displacement")
RIVAL_KINDS = ("brick_texture_displacement", "image_displacement", "anisotropic", "bump")


# ------------------------------------------------------------------------------------------
# the scene and the materials (run inside a case's own process)

def _planes():
    import bpy

    return sorted((o for o in bpy.data.objects if o.type == "MESH"), key=lambda o: o.name)


def _scene(resolution, kind="open"):
    """The shared scene; ``"indirect"`` adds a facing wall (carrying the same material, out of
    view) and a bright sky, so many reflected and bounced rays hit the material."""
    from .. import render

    render.reset()
    plane = render.uv_plane(SIZE, name="Plane")
    render.sun(SUN_DIRECTION, strength=3.0)
    if kind == "indirect":
        wall = render.uv_plane(SIZE, name="Plane Wall", location=(0.0, SIZE * 0.5, SIZE * 0.5))
        wall.rotation_euler = (math.radians(90.0), 0.0, 0.0)  # facing the floor, lit by the sun
        wall.visible_camera = False
        wall.data = plane.data  # the same mesh, so the same material
        render.world_color((0.6, 0.65, 0.7))
    else:
        render.world_color((0.05, 0.06, 0.08))
    # the plane fills the image: its foreshortened side spans SIZE · cos(view)
    render.camera_ortho(SIZE * math.cos(math.radians(VIEW_DEG)) * 0.95, view_deg=VIEW_DEG,
                        azimuth_deg=AZIMUTH_DEG)
    render.configure(engine="cycles", samples=SAMPLES, resolution=resolution)
    return plane


def _brick_values():
    """The brick wall generator's default brick, as ``addon.core.brick`` keywords."""
    from ...addon import generators
    from ..core.brick import PARAMS, keyword_values

    defaults = generators.get("brick_wall").defaults()
    return keyword_values({param.name: defaults[param.name] for param in PARAMS if param.name in defaults})


def _height_image():
    """The parallax demo relief as an ``IMAGE_TEXELS``² float image (the image rows' heightmap)."""
    import bpy

    from ..core.pom import demo_height_image
    from ..images import float_image

    if "Cost Heightmap" in bpy.data.images:
        return bpy.data.images["Cost Heightmap"]
    return float_image("Cost Heightmap", demo_height_image(IMAGE_TEXELS))


def _plain(tree):
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    tree.links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])
    return bsdf, output


def _displace(material, obj, height_socket, scale):
    from ..render import displacement

    tree = material.node_tree
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    node = tree.nodes.new("ShaderNodeDisplacement")
    node.space = "OBJECT"
    node.inputs["Midlevel"].default_value = 1.0  # the mesh surface at the top, as the tracers
    node.inputs["Scale"].default_value = scale
    tree.links.new(height_socket, node.inputs["Height"])
    tree.links.new(node.outputs["Displacement"], output.inputs["Displacement"])
    displacement._displacement_only(material)
    modifier = obj.modifiers.new("Subdivision", "SUBSURF")
    modifier.subdivision_type = "SIMPLE"
    displacement._adaptive(obj, modifier, bpy_scene(), DICING_PX)


def bpy_scene():
    import bpy

    return bpy.context.scene


def _surface_uv_socket(tree, map_name=""):
    node = tree.nodes.new("ShaderNodeUVMap")
    node.uv_map = map_name
    return node.outputs["UV"]


def _generator_values(spec, key):
    """A generator case's ``values`` or ``other``, with the heightmap image when it reads one."""
    return {**spec[key], **({"Height Image": _height_image()} if spec.get("height_image") else {})}


_registered = []  # the add-on registers once per process


def build_case(case, plane):
    """Fill the plane's material for ``case``; returns (material, seconds to build it)."""
    import time

    import bpy

    from ... import register
    from ...addon import compat, generators

    spec = CASES[case]
    kind = spec["kind"]
    start = time.perf_counter()
    if kind == "generator":
        if not _registered:
            register()
            _registered.append(True)
        generators.apply([plane], spec["key"], _generator_values(spec, "values"), backend="NODES")
        material = plane.active_material
        return material, time.perf_counter() - start
    material = compat.new_material(case)
    plane.data.materials.append(material)
    tree = material.node_tree
    bsdf, output = _plain(tree)
    if kind == "bumpkit_displacement":
        from ...node_groups.brick import ensure as brick_group, node as brick_node

        values = _brick_values()
        height = brick_node(tree, brick_group(f"{case} Height", height_only=True, **values),
                            _surface_uv_socket(tree))
        bricks = brick_node(tree, brick_group(f"{case} Brick", **values), _surface_uv_socket(tree))
        tree.links.new(bricks.outputs["Color"], bsdf.inputs["Base Color"])
        _displace(material, plane, height.outputs["Height"], _brick_depth() * SIZE)
    elif kind == "brick_texture_displacement":
        brick = tree.nodes.new("ShaderNodeTexBrick")
        brick.inputs["Scale"].default_value = 4.0
        tree.links.new(_surface_uv_socket(tree), brick.inputs["Vector"])
        tree.links.new(brick.outputs["Color"], bsdf.inputs["Base Color"])
        _displace(material, plane, brick.outputs["Fac"], _brick_depth() * SIZE)
    elif kind in ("image_displacement", "bump"):
        texture = tree.nodes.new("ShaderNodeTexImage")
        texture.image = _height_image()
        texture.interpolation = "Linear"
        tree.links.new(_surface_uv_socket(tree), texture.inputs["Vector"])
        if kind == "bump":
            bump = tree.nodes.new("ShaderNodeBump")
            bump.inputs["Distance"].default_value = 0.05 * SIZE
            tree.links.new(texture.outputs["Color"], bump.inputs["Height"])
            tree.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
        else:
            _displace(material, plane, texture.outputs["Color"], 0.05 * SIZE)
    elif kind == "anisotropic":
        bsdf.inputs["Metallic"].default_value = 1.0
        bsdf.inputs["Roughness"].default_value = 0.3
        bsdf.inputs["Anisotropic"].default_value = 0.8
        tangent = tree.nodes.new("ShaderNodeTangent")
        tangent.direction_type = "UV_MAP"
        tree.links.new(tangent.outputs["Tangent"], bsdf.inputs["Tangent"])
    bpy.context.view_layer.update()
    return material, time.perf_counter() - start


def _brick_depth():
    from ...addon import generators

    return generators.get("brick_wall").defaults()["Depth"]


def count_nodes(tree, *, expanded):
    """Nodes of ``tree`` and its groups: each group once, or once per Group node (``expanded``)."""
    seen = set()

    def count(t):
        total = 0
        for node in t.nodes:
            total += 1
            sub = getattr(node, "node_tree", None) if node.bl_idname == "ShaderNodeGroup" else None
            if sub is not None and (expanded or sub.name not in seen):
                seen.add(sub.name)
                total += count(sub)
        return total

    return count(tree)


def rebuild_seconds(case, material):
    """Apply the case's values to the material after building it with ``other``: the time of
    the second apply (an option change in the sidebar rebuilds exactly so)."""
    import time

    from ...addon import generators

    spec = CASES[case]
    if spec["kind"] != "generator":
        return None
    plane = _planes()[0]
    generators.apply([plane], spec["key"], _generator_values(spec, "other"), backend="NODES", material=material)
    start = time.perf_counter()
    generators.apply([plane], spec["key"], _generator_values(spec, "values"), backend="NODES", material=material)
    return time.perf_counter() - start


def _tracer_node(material):
    """The POM group node of a traced generator material, or ``None``."""
    for node in material.node_tree.nodes:
        tree = getattr(node, "node_tree", None)
        if node.bl_idname == "ShaderNodeGroup" and tree is not None and "UV" in node.outputs \
                and "Shadow" in node.outputs:
            return node
    return None


def hit_uv(material, resolution):
    """Exact-mode render of the hit UV (traced, or the displaced surface's) and the flat surface
    UV at each pixel centre the plane covers in both: ((N, 2), (N, 2)), or ``None`` when
    nothing is traced."""
    from .. import render

    tree = material.node_tree
    tracer = _tracer_node(material)
    if tracer is not None:
        surface = tracer.inputs["UV"].links[0].from_socket
        hit = tracer.outputs["UV"]
    elif material.node_tree.nodes.get("Displacement") is not None:
        surface = None
        hit = _surface_uv_socket(tree)
    else:
        return None
    render.aov_output(tree, hit, "hit_uv")
    aovs = {"hit_uv": "COLOR"}
    if surface is not None:
        render.aov_output(tree, surface, "surface_uv")
        aovs["surface_uv"] = "COLOR"
    result = render.render(aovs=aovs, resolution=resolution, exact=True)
    covered = result.alpha > 0.5
    hit_pixels = result.aovs["hit_uv"][..., :2]
    if surface is None:  # displacement: the flat surface UV is the same scene without it
        flat, flat_covered = _flat_uv(resolution)
        covered &= flat_covered
    else:
        flat = result.aovs["surface_uv"][..., :2]
    return hit_pixels[covered], flat[covered]


def _flat_uv(resolution):
    import bpy

    from .. import render

    plane = next(o for o in bpy.data.objects if o.type == "MESH")
    for modifier in list(plane.modifiers):
        plane.modifiers.remove(modifier)
    material, tree, emission = render.emission_material("Flat UV")
    plane.data.materials.clear()
    plane.data.materials.append(material)
    tree.links.new(_surface_uv_socket(tree), emission.inputs["Color"])
    result = render.render(resolution=resolution, exact=True)
    return result.combined[..., :2], result.alpha > 0.5


def view_vector():
    """Tangent-space unit vector towards the eye (the plane's tangent frame is the world's)."""
    theta, phi = math.radians(VIEW_DEG), math.radians(AZIMUTH_DEG)
    return np.float32([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])


def _demo_tiles():
    from ..generators.materials import DEMO_TILES

    return DEMO_TILES.default


def height_function(name, depth_out):
    """The exact height of a case (numpy, (N, 2) UV → (N,)) and its depth (UV units)."""
    from ..core import pom

    if name == "brick":
        from ..core.brick import brick_height

        values = _brick_values()
        depth_out.append(_brick_depth())
        return lambda q: brick_height(q[:, 0], q[:, 1], **values)
    if name == "demo":  # the sidebar's demo relief: Demo Tiles repeats, Depth per repeat
        from ..generators.materials import PARALLAX_DEPTH

        tiles = _demo_tiles()
        depth_out.append(PARALLAX_DEPTH.default / tiles)
        return lambda q: pom.demo_height(q, tiles)
    if name == "image":
        depth_out.append(0.05)
        return pom.bilinear_sampler(pom.demo_height_image(IMAGE_TEXELS))
    raise ValueError(f"height={name!r}: allowed are 'brick', 'demo', 'image'")


def truth_uv(height, flat_uv, depth):
    """The numpy truth: hit UVs (N, 2) of the view ray from each surface UV (N, 2)."""
    from ..core import pom

    view = np.tile(view_vector(), (len(flat_uv), 1))
    return pom.trace(height, flat_uv, view, depth=depth, min_steps=TRUTH_STEPS, max_steps=TRUTH_STEPS,
                     refinement="secant", refine_steps=TRUTH_REFINE).uv


def uv_error(hit, flat, height_name):
    """p95 and p99 of |hit - truth| (largest axis, in texels of a ``TEXELS``² map) over pixels."""
    depth = []
    height = height_function(height_name, depth)
    flat = flat.reshape(-1, 2).astype(np.float32)
    hit = hit.reshape(-1, 2).astype(np.float64)
    truth = truth_uv(height, flat, depth[0]).astype(np.float64)
    wrapped = np.abs(hit - truth)
    wrapped = np.minimum(wrapped, 1.0 - wrapped)  # UVs repeat: one tile apart is no error
    error = wrapped.max(-1) * TEXELS
    error = error[np.isfinite(error)]
    return {"uv_error_texels_p95": float(np.percentile(error, 95)),
            "uv_error_texels_p99": float(np.percentile(error, 99))}


def peak_rss_mb():
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class _plain_surface:
    """Within: the plane carries a plain Principled BSDF (no displacement, modifiers off)."""

    def __init__(self, plane):
        self.plane = plane

    def __enter__(self):
        from ...addon import compat

        plain = compat.new_material("Plain Principled")
        _plain(plain.node_tree)
        self.material, self.plane.material_slots[0].material = self.plane.material_slots[0].material, plain
        self.modifiers = [m for m in self.plane.modifiers if m.show_render]
        for modifier in self.modifiers:
            modifier.show_render = False

    def __exit__(self, *error):
        self.plane.material_slots[0].material = self.material
        for modifier in self.modifiers:
            modifier.show_render = True


def cycles_worker(case, resolution, fidelity):
    """Everything measured in Cycles for ``case`` (a JSON-able dict)."""
    import time

    from .. import render

    plane = _scene(resolution, CASES[case].get("scene", "open"))
    material, build = build_case(case, plane)
    result = {"build_seconds": build, "nodes": count_nodes(material.node_tree, expanded=False),
              "nodes_expanded": count_nodes(material.node_tree, expanded=True)}
    rebuild = rebuild_seconds(case, material)
    if rebuild is not None:
        result["rebuild_seconds"] = rebuild
    scene = bpy_scene()
    scene.render.film_transparent = False

    def once(samples=SAMPLES):
        """(wall seconds, CPU seconds of every thread) of one render."""
        start, start_cpu = time.perf_counter(), time.process_time()
        render.render(exact=False, resolution=resolution, samples=samples)
        return time.perf_counter() - start, time.process_time() - start_cpu

    def best_of_two():
        first, second = once(), once()
        return min(first[0], second[0]), min(first[1], second[1])

    once(1)  # warm-up (one sample is enough): kernels loaded, images and geometry prepared once
    result["seconds"], result["cpu_seconds"] = best_of_two()
    result["peak_rss_mb"] = peak_rss_mb()
    with _plain_surface(plane):  # right after, so both see the same load on a shared machine
        once(1)
        result["principled_seconds"], result["principled_cpu_seconds"] = best_of_two()
    height_name = CASES[case].get("height")
    if fidelity and height_name:
        hit = hit_uv(material, resolution)
        if hit is not None:
            result.update(uv_error(*hit, height_name))
    return result


def eevee_worker(cases):
    """EEVEE's first render of each case after the engine rendered a trivial material.

    One process for all cases (starting EEVEE on software GL takes about a minute): each case
    is a material of its own, compiled afresh (Mesa's shader cache is off), so the time is its
    compile and first render; the engine, the world and the trivial material stay warm.
    """
    import time

    from .. import render

    from ...addon import compat

    seconds = {}
    for case in (*cases, "principled"):  # Principled once more at the end: the faster of the two counts
        plane = _scene(EEVEE_RESOLUTION)
        warm = compat.new_material("Warm-up")  # a Principled of different code: a Math node on roughness
        bsdf, _ = _plain(warm.node_tree)
        half = warm.node_tree.nodes.new("ShaderNodeMath")
        warm.node_tree.links.new(half.outputs[0], bsdf.inputs["Roughness"])
        plane.data.materials.append(warm)
        render.render(engine="eevee", resolution=EEVEE_RESOLUTION, samples=1, exact=False)
        plane.data.materials.clear()
        build_case(case, plane)
        start = time.perf_counter()
        render.render(engine="eevee", resolution=EEVEE_RESOLUTION, samples=1, exact=False)
        elapsed = time.perf_counter() - start
        seconds[case] = min(elapsed, seconds.get(case, elapsed))
        print(f"cost: {case} (eevee) {elapsed:.2f} s", file=sys.stderr, flush=True)
    return seconds


def worker_main():
    """Entry of a case's process: argv[1] is JSON {"case", "engine", "resolution", "fidelity"}."""
    job = json.loads(sys.argv[1])
    if job["engine"] == "eevee":
        result = eevee_worker(job["cases"])
    else:
        result = cycles_worker(job["case"], tuple(job["resolution"]), job["fidelity"])
    print("BUMPKIT_COST " + json.dumps(result), flush=True)


def run_case(case, engine, resolution, fidelity, timeout=3600):
    """Run one case (EEVEE: a list of cases) in a fresh process; its measurements, or raise
    with its last error line."""
    from ..render.batch import _BOOT

    env = dict(os.environ, EGL_PLATFORM="surfaceless", MESA_SHADER_CACHE_DISABLE="true")
    code = _BOOT + "from bumpkit.addon.bench.cost import worker_main\nworker_main()\n" \
        "from bumpkit.addon.compat import exit_bpy_module\nexit_bpy_module(0)\n"
    job = json.dumps({"case": case, "cases": case, "engine": engine, "resolution": list(resolution),
                      "fidelity": fidelity})
    done = subprocess.run([sys.executable, "-c", code, job], stdout=subprocess.PIPE, text=True, env=env,
                          timeout=timeout, stderr=subprocess.PIPE if engine == "cycles" else None)
    for line in done.stdout.splitlines():
        if line.startswith("BUMPKIT_COST "):
            return json.loads(line[len("BUMPKIT_COST "):])
    last = ((done.stderr or "").strip().splitlines() or [f"exit status {done.returncode}"])[-1]
    raise RuntimeError(f"cost case {case!r} ({engine}) failed: {last}")


# ------------------------------------------------------------------------------------------
# the bake lever's own error (numpy)

def bake_errors(procedural, sampler, depth, steps=32):
    """The bake lever's own error: ``sampler`` (the bake's bilinear read) against ``procedural``
    (both (N, 2) UV → (N,)) in height at random points, and in the hit UV (texels of
    ``TEXELS``²) of ``steps``-step traces through either on the cost scene's view."""
    from ..core import pom

    rng = np.random.default_rng(0)
    points = rng.random((200_000, 2), dtype=np.float32)
    height = np.abs(sampler(points) - procedural(points))
    flat = rng.random((40_000, 2), dtype=np.float32)
    view = np.tile(view_vector(), (len(flat), 1))
    reference = pom.trace(procedural, flat, view, depth=depth, min_steps=8, max_steps=steps).uv
    baked = pom.trace(sampler, flat, view, depth=depth, min_steps=8, max_steps=steps).uv
    diff = np.abs(baked.astype(np.float64) - reference)
    diff = np.minimum(diff, 1.0 - diff).max(-1) * TEXELS
    return {"height_error_max": float(height.max()), "height_error_p99": float(np.percentile(height, 99)),
            "hit_uv_error_texels_max": float(diff.max()), "hit_uv_error_texels_p99": float(np.percentile(diff, 99))}


def bake_rows(sizes, steps=32):
    """Rows of the baked brick height against the procedural one, and of the parallax demo
    relief's bake at the sidebar's Demo Tiles (see the module docstring)."""
    import time

    from ...node_groups.brick_wall import bake_height
    from ..core import pom
    from ..core.brick import brick_height

    values = _brick_values()
    procedural = lambda q: brick_height(q[:, 0], q[:, 1], **values)  # noqa: E731
    for size in sizes:
        start = time.perf_counter()
        image = bake_height(values, size)
        seconds = time.perf_counter() - start
        yield row("numpy", f"bake {size}", {"size": size, "steps": steps},
                  bake_errors(procedural, pom.bilinear_sampler(image), _brick_depth(), steps), seconds)
    yield demo_bake_row(steps)


def demo_bake_row(steps=32):
    """The row of the parallax demo relief's bake (``core.pom.demo_bake``)."""
    import time

    from ...node_groups.pom import DEMO_BAKE_TEXELS
    from ..core import pom

    start = time.perf_counter()
    bake = pom.demo_bake(DEMO_BAKE_TEXELS)
    seconds = time.perf_counter() - start
    depth = []
    procedural = height_function("demo", depth)
    tiles = _demo_tiles()
    sampler = pom.demo_bake_sampler(bake, tiles)
    return row("numpy", f"demo bake {DEMO_BAKE_TEXELS}", {"size": DEMO_BAKE_TEXELS, "steps": steps, "relief": "demo",
                                                          "tiles": tiles},
               bake_errors(procedural, sampler, depth[0], steps), seconds)


# ------------------------------------------------------------------------------------------
# the bench

def _backend(case):
    kind = CASES[case]["kind"]
    return "blender" if kind in RIVAL_KINDS or kind == "principled" else "nodes"


def _timed_rounds(results):
    """One case's measurement from its rounds (each a ``cycles_worker`` result, the first with the
    fidelity): the first round's figures, and the Cycles ratios as the median over the rounds
    with their lowest and highest (``_min``, ``_max``) and each round's (``_rounds``, in order;
    the report keeps these lists with the row's parameters)."""
    merged = dict(results[0])
    for ratio, seconds, plain in (("cycles_ratio", "seconds", "principled_seconds"),
                                  ("cycles_cpu_ratio", "cpu_seconds", "principled_cpu_seconds")):
        ratios = [r[seconds] / r[plain] for r in results]
        merged[ratio] = median(ratios)
        if len(results) > 1:  # each round's too, so two cases compare round by round
            merged[f"{ratio}_min"], merged[f"{ratio}_max"] = min(ratios), max(ratios)
            merged[f"{ratio}_rounds"] = ratios
    merged["seconds"] = median([r["seconds"] for r in results])
    merged["peak_rss_mb"] = max(r["peak_rss_mb"] for r in results)
    for key in ("principled_seconds", "principled_cpu_seconds", "cpu_seconds"):
        merged.pop(key)
    if len(results) > 1:
        merged["rounds"] = len(results)
    return merged


def rows(quick, cases=None, rounds=1):
    """The bench's rows; ``cases``: only these (and the Principled rows they are divided by),
    without the bake rows. ``rounds``: how often every case's Cycles process runs, all cases
    once a round in turn, so that a change of the machine's load hits them alike; the Cycles
    ratios are then the median over the rounds, with their range."""
    if not isinstance(rounds, int) or isinstance(rounds, bool) or not 1 <= rounds <= 20:
        raise ValueError(f"rounds={rounds!r}: allowed is a whole number from 1 to 20")
    resolution = QUICK_RESOLUTION if quick else RESOLUTION
    chosen = cases
    if cases is not None:
        unknown = [case for case in cases if case not in CASES]
        if unknown:
            raise ValueError(f"cases={', '.join(unknown)}: allowed are {', '.join(CASES)}")
        plains = {"principled" + (" " + CASES[c]["scene"] if "scene" in CASES[c] else "") for c in cases}
        cases = tuple(dict.fromkeys([*sorted(plains), *cases]))
    else:
        cases = QUICK_CASES if quick else tuple(CASES)
    timed = {}
    for turn in range(rounds):
        for case in cases:
            if turn and case not in timed:
                continue  # it failed in the first round
            print(f"cost: {case} (cycles, round {turn + 1} of {rounds})", file=sys.stderr, flush=True)
            try:
                result = run_case(case, "cycles", resolution, fidelity=turn == 0)
                timed.setdefault(case, []).append(result)
                print(f"cost: {case} {result}", file=sys.stderr, flush=True)
            except RuntimeError as error:  # one broken case must not cost the whole run
                print(error, file=sys.stderr, flush=True)
    measured = {case: _timed_rounds(results) for case, results in timed.items() if len(results) == rounds}
    cases = tuple(case for case in cases if case in measured)
    compiled = [case for case in cases if "scene" not in CASES[case]]
    for case, seconds in run_case(compiled, "eevee", EEVEE_RESOLUTION, fidelity=False).items():
        measured[case]["eevee_seconds"] = seconds
    for case in cases:
        m = dict(measured[case])
        plain = measured["principled" + (" " + CASES[case]["scene"] if "scene" in CASES[case] else "")]
        seconds = m.pop("seconds")  # the ratios are to the Principled timed beside it
        peak = m["peak_rss_mb"]
        if "eevee_seconds" in m:
            m["eevee_compile_ratio"] = m["eevee_seconds"] / plain["eevee_seconds"]
        m["extra_rss_mb"] = peak - plain["peak_rss_mb"]
        spec = CASES[case]
        params = {"setting": case, **({"generator": spec["key"], "values": spec["values"]}
                                      if spec["kind"] == "generator" else {"kind": spec["kind"]})}
        params |= {key: m.pop(key) for key in list(m) if key.endswith("_rounds")}  # lists: not metrics
        yield row(_backend(case), case, params, m, seconds, peak_mb=peak)
    if chosen is None:
        yield from bake_rows((512,) if quick else (512, 1024, 2048))



# ---------------------------------------------------------------------------------------------
# README tables (``python -m bumpkit docs`` fills the blocks ``bench:cost-NAME``)


def _error(value):
    """A texel error as the README prints it: two decimals, one significant digit below 0.01."""
    return f"{value:.1g}" if value < 0.01 else f"{value:.2f}"


def readme_tables(report):
    """{name: markdown table} of the README, from a report of this bench: ``cases`` (one row per
    rendered case) and ``bakes`` (the bake lever's own error)."""
    from . import markdown_table

    cases, bakes = [], []
    for r in report["rows"]:
        m = r["metrics"]
        if r["backend"] == "numpy":
            bakes.append([f'{r["variant"]}²', f'{r["seconds"]:.2f}',
                          f'{m["height_error_max"]:.3f} / {m["height_error_p99"]:.3f}',
                          f'{m["hit_uv_error_texels_max"]:.2f} / {m["hit_uv_error_texels_p99"]:.2f}'])
            continue
        error = (f'{_error(m["uv_error_texels_p95"])} / {_error(m["uv_error_texels_p99"])}'
                 if "uv_error_texels_p95" in m else "–")
        cases.append([r["variant"], f'{m["cycles_ratio"]:.1f}×',
                      f'{m["cycles_cpu_ratio"]:.1f}×' if "cycles_cpu_ratio" in m else "–", f'{r["seconds"]:.2f}',
                      f'{m["eevee_compile_ratio"]:.1f}×' if "eevee_compile_ratio" in m else "–",
                      f'{m["rebuild_seconds"]:.2f}' if "rebuild_seconds" in m else "–",
                      f'{m["nodes"]} ({m["nodes_expanded"]})', f'{m["peak_rss_mb"]:.0f} (+{m["extra_rss_mb"]:.0f})',
                      error])
    return {
        "cases": markdown_table(["case", "Cycles × Principled", "Cycles CPU time × Principled", "s", "EEVEE compile × Principled", "rebuild s",
                                 "nodes (expanded)", "peak RSS MB (+ over Principled)",
                                 "UV error p95 / p99 (texels)"], cases),
        "bakes": markdown_table(["bake", "seconds (numpy)", "height error max / p99",
                                 "hit UV error max / p99 (texels of 256²)"], bakes),
    }
