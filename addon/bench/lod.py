# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the tracer's level of detail (``bumpkit bench lod``): no LOD, LOD by camera depth,
LOD by texel footprint, on a scene where far pixels cover many texels of relief.

Scene: a ground plane of ``EXTENT`` scene units, a tiled fBm relief (``TEXELS``² texels per
repeat, one repeat = ``TILE`` scene units = one UV unit, depth ``DEPTH`` UV units, REPEAT and
linear filtering in every backend), seen by a perspective camera ``CAMERA_HEIGHT`` above it,
looking ``PITCH_DEG`` down towards the horizon (``FOV_DEG`` across, ``RESOLUTION``): the near
rows cover less than a texel per pixel, the far ones tens.

Tracer: 32 linear steps (Min Steps 8) + 3 secant steps. Variants: ``off``; ``depth`` (LOD Start
/ Length at their defaults) and ``depth tuned`` (fading over the camera depths where the image's
centre column goes from ``LOD Footprint Start`` to Start + Length texels per pixel: what an
artist would set for this camera); ``footprint`` (the parameters' defaults, 1 → 4 texels per
pixel: the parallax and the step count fade) and ``footprint steps`` (the step count alone). The node group gets its LOD Pixel Size from the scene camera by a driver
(``pom.drive_pixel_size``); the OSL script reads the UV's screen derivatives.

Truth: :func:`.pom.cast_bilinear` (exact hits on the bilinear relief, float64), wrapped.
Metrics over the pixels the plane covers fully:
- per sample, at the pixel centres, from the Cycles render (exact mode, 1 sample):
  ``uv_error_texels_p95`` / ``_p99`` / ``_max`` (|ΔUV| × texels) and ``image_error_p95`` /
  ``_p99`` / ``_max`` (the relief's height read at the traced UV against at the true UV, the
  picture a texture mapped by the traced UV shows, 0..1);
- footprint-averaged: ``footprint_image_error_p95`` / ``_p99`` / ``_max``, the pixel's mean of
  that picture over k × k stratified rays (k = the pixel row's largest footprint in texels,
  ``SUPERSAMPLES_MIN`` .. ``SUPERSAMPLES_MAX``) against the mean of the exact cast's over the
  same rays: what a many-sample render shows. The tracer's side is its numpy mirror (tied to
  the node group and the OSL script by the golden tests), so the figure has no sampling noise;
  ``vs_numpy_uv_texels_max`` says how far the Cycles render is from that mirror at the pixel
  centres.
- ``seconds``: Cycles at ``SAMPLES`` samples (``QUICK_SAMPLES`` with ``--quick``), the best of
  ``REPEAT`` renders timed in rounds (every material once a round, after a warm-up round); rows
  ``plain UV`` (no tracing) and the node group's early-out branches (``pom.early_out_shader``:
  the only way a node graph skips the stages a faded ray does not need).
The footprint the node group estimates against the exact one is a row (``footprint_ratio_*``),
and the driver's cost a row (``driver``: milliseconds per scene update after a lens change, with 64 driven nodes and with none).
"""

import math
import time

import numpy as np

from ..core import pom as core
from . import figure, markdown_table, row, timed
from .pom import cast_bilinear, fbm_image

ERROR_METRIC = "footprint_image_error_p99"
RESOLUTION = (256, 128)
QUICK_RESOLUTION = (128, 64)
TEXELS = 64
TILE = 4.0              # scene units per repeat of the relief (= one UV unit)
DEPTH = 0.0125          # UV units: 0.05 scene units
EXTENT = 40.0           # scene units, the ground plane's side
CAMERA_HEIGHT = 1.5     # scene units above the plane
PITCH_DEG = 15.0        # the camera looks this far below the horizon
FOV_DEG = 40.0          # across the image
STEPS, MIN_STEPS, SECANT = 32, 8, 3
SAMPLES, QUICK_SAMPLES = 32, 16  # of the timed renders
REPEAT = 3
SUPERSAMPLES_MIN, SUPERSAMPLES_MAX = 2, 8
VARIANTS = ("off", "depth", "depth tuned", "footprint", "footprint steps")
SWEEP_STARTS = (1.0, 4.0, 16.0, 32.0)  # LOD Footprint Start of the numpy sweep (Length 3 × Start)
BRANCHED = ("off", "footprint", "footprint steps")  # node variants also rendered with early-out branches
OSL_LOD = {"off": 0, "depth": 1, "depth tuned": 1, "footprint": 2, "footprint steps": 3}
DRIVEN_NODES = 64


def relief():
    return fbm_image(TEXELS, seed=5)


def sampler(image):
    """numpy ``sample_height`` as the shaders read the relief: bilinear, REPEAT."""
    return core.bilinear_sampler(image, wrap=True)


# scene ---------------------------------------------------------------------------------------------
def build_scene(image_path):
    """The ground plane and camera in a fresh file; returns (plane, camera, height image)."""
    import bpy

    from .. import render

    render.reset()
    half = EXTENT / 2
    corners = np.array([(-half, -half, 0.0), (half, -half, 0.0), (half, half, 0.0), (-half, half, 0.0)])
    uvs = corners[:, :2] / TILE + 0.5  # one UV unit per repeat, as cast_bilinear places it
    plane = render.uv_mesh(corners, [[0, 1, 2, 3]], uvs[None], name="Ground")
    data = bpy.data.cameras.new("Camera")
    data.type, data.sensor_fit = "PERSP", "AUTO"
    data.angle = math.radians(FOV_DEG)
    data.clip_start, data.clip_end = 0.01, 4 * EXTENT
    camera = bpy.data.objects.new("Camera", data)
    camera.location = (0.0, -half + 0.5, CAMERA_HEIGHT)
    camera.rotation_euler = (math.radians(90.0 - PITCH_DEG), 0.0, 0.0)
    bpy.context.scene.collection.objects.link(camera)
    bpy.context.scene.camera = camera
    bpy.context.view_layer.update()
    height = bpy.data.images.load(image_path, check_existing=True)
    height.colorspace_settings.name = "Non-Color"
    return plane, camera, height


def rays_at(camera, width, height, x, y):
    """(origin (3,), directions (..., 3) unit) of perspective rays through the image points
    ``x``, ``y`` (pixels from the top-left corner, any shape; pixel centres at i + 0.5), sensor
    fit on the wider side as Blender's Auto fit."""
    m = np.array(camera.matrix_world, np.float64)
    right, up, back = (m[:3, i] / np.linalg.norm(m[:3, i]) for i in range(3))
    span = 2 * math.tan(camera.data.angle / 2) / max(width, height)  # image-plane size of a pixel at depth 1
    c = (np.asarray(x, np.float64) - width / 2) * span
    r = (height / 2 - np.asarray(y, np.float64)) * span
    directions = c[..., None] * right + r[..., None] * up - back
    return m[:3, 3], directions / np.linalg.norm(directions, axis=-1, keepdims=True)


def ground_hit(origin, directions):
    """(uv (..., 2) plane UVs, point (..., 3), covered (...) bool) of rays on the plane z = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / directions[..., 2]
    point = origin + np.nan_to_num(t)[..., None] * directions
    covered = (t > 0) & (np.abs(point[..., :2]).max(-1) < EXTENT / 2)
    return point[..., :2] / TILE + 0.5, point, covered


class Rays:
    """Rays of one image: the pixel centres (k = 1) or each pixel's k × k stratified sub-rays
    (k per image row); flat arrays with ``pixel`` the flat pixel index of each ray."""

    def __init__(self, camera, resolution, per_row=None):
        width, height = resolution
        xs, ys, pixel = [], [], []
        for j in range(height):
            k = 1 if per_row is None else int(per_row[j])
            sub = (np.arange(k) + 0.5) / k
            column, across, down = np.meshgrid(np.arange(width), sub, sub, indexing="ij")  # (W, k, k)
            xs.append((column + across).ravel())
            ys.append((j + down).ravel())
            pixel.append(np.repeat(j * width + np.arange(width), k * k))
        self.x, self.y, self.pixel = np.concatenate(xs), np.concatenate(ys), np.concatenate(pixel)
        self.resolution = resolution
        self.origin, self.directions = rays_at(camera, width, height, self.x, self.y)
        self.uv, self.point, self.covered = ground_hit(self.origin, self.directions)
        back = np.array(camera.matrix_world, np.float64)[:3, 2]
        self.zdepth = (self.origin - self.point) @ back / np.linalg.norm(back)
        self.view = -self.directions  # tangent space: the plane's T, B, N are X, Y, Z
        self.camera = camera

    def derivatives(self, eps=1e-3):
        """(dUV/dx, dUV/dy) (n, 2): the UV's screen derivatives, as Cycles' ray differentials give them."""
        width, height = self.resolution

        def uv(dx, dy):
            return ground_hit(*rays_at(self.camera, width, height, self.x + dx, self.y + dy))[0]

        return (uv(eps, 0) - uv(-eps, 0)) / (2 * eps), (uv(0, eps) - uv(0, -eps)) / (2 * eps)

    def mean(self, values):
        """Per-pixel mean (H·W,) of per-ray ``values`` (n,)."""
        width, height = self.resolution
        total = np.bincount(self.pixel, weights=values, minlength=width * height)
        return total / np.bincount(self.pixel, minlength=width * height)

    def full(self):
        """(H·W,) bool: pixels all of whose rays meet the plane."""
        width, height = self.resolution
        return np.bincount(self.pixel, weights=~self.covered, minlength=width * height) == 0


def exact_footprint(rays):
    """Texels per pixel along the footprint's long axis from the UV's true screen derivatives
    (full ray differentials), (n,): the supersampling's measure and the estimates' judge."""
    dx, dy = rays.derivatives()
    return core.uv_footprint(dx, dy, np.ones(len(dx)), TEXELS)


def cycles_footprint(rays):
    """Texels per pixel as the OSL script measures them in Cycles (``core.uv_footprint``), (n,):
    Cycles' compact differential of a camera ray is the mean length of the direction's change
    over one pixel right and one down, times the hit distance, spread isotropically in the
    surface plane (so ``|Dx(UV)|`` = that radius over the tile length)."""
    width, height = rays.resolution
    _, right = rays_at(rays.camera, width, height, rays.x + 1, rays.y)
    _, down = rays_at(rays.camera, width, height, rays.x, rays.y + 1)
    spread = 0.5 * (np.linalg.norm(right - rays.directions, axis=-1) + np.linalg.norm(down - rays.directions, axis=-1))
    radius = np.linalg.norm(rays.point - rays.origin, axis=-1) * spread / TILE
    duv = np.stack([radius, np.zeros_like(radius)], -1)
    return core.uv_footprint(duv, duv, rays.view[:, 2], TEXELS)


def node_footprint(rays):
    """Texels per pixel as the node group estimates them (``core.texel_footprint``), (n,)."""
    import bpy

    from ...node_groups.pom import pixel_size

    return core.texel_footprint(rays.zdepth, rays.view[:, 2], pixel_size(rays.camera, bpy.context.scene), TILE, TEXELS)


def tuned_depth(camera, resolution):
    """(LOD Start, LOD Length) in camera depth: where the centre column's footprint crosses the
    footprint defaults (1 and 4 texels per pixel), found on that column's pixel centres."""
    width, height = resolution
    column = Rays(camera, resolution)
    centre = (column.pixel % width == width // 2) & column.covered
    texels, depth = node_footprint(column)[centre], column.zdepth[centre]
    order = np.argsort(depth)
    start = core.LOD_FOOTPRINT_START.default
    at = np.interp([start, start + core.LOD_FOOTPRINT_LENGTH.default], texels[order], depth[order])
    return float(at[0]), float(at[1] - at[0])


def lod_values(variant, camera, resolution):
    """The LOD sockets of ``variant`` (by parameter name)."""
    if variant == "depth":
        return {core.LOD_START.name: core.LOD_START.default, core.LOD_LENGTH.name: core.LOD_LENGTH.default}
    if variant == "depth tuned":
        start, length = tuned_depth(camera, resolution)
        return {core.LOD_START.name: start, core.LOD_LENGTH.name: length}
    if variant.startswith("footprint"):
        return {core.LOD_TEXELS.name: float(TEXELS), core.LOD_FOOTPRINT_START.name: core.LOD_FOOTPRINT_START.default,
                core.LOD_FOOTPRINT_LENGTH.name: core.LOD_FOOTPRINT_LENGTH.default}
    return {}


def numpy_trace(rays, variant, values, *, backend="nodes", refinement="secant"):
    """The numpy tracer of ``variant`` on ``rays`` (covered ones); ``backend`` "nodes" or "osl"
    chooses how the footprint is measured. Returns traced UVs (n, 2) (NaN where not covered)."""
    image = relief()
    sel = rays.covered
    fade = step_fade = None
    if variant.startswith("depth"):
        fade = core.lod_fade(rays.zdepth[sel], values[core.LOD_START.name], values[core.LOD_LENGTH.name])
    elif variant.startswith("footprint"):
        texels = (cycles_footprint(rays) if backend == "osl" else node_footprint(rays))[sel]
        step_fade = core.lod_fade(texels, values[core.LOD_FOOTPRINT_START.name], values[core.LOD_FOOTPRINT_LENGTH.name])
        fade = step_fade if variant == "footprint" else None
    result = core.trace(sampler(image), rays.uv[sel].astype(np.float32), rays.view[sel].astype(np.float32),
                        depth=DEPTH, min_steps=MIN_STEPS, max_steps=STEPS, refinement=refinement, refine_steps=SECANT,
                        fade=fade, step_fade=step_fade)
    uv = np.full(rays.uv.shape, np.nan)
    uv[sel] = result.uv
    return uv


def truth(rays):
    """The exact cast's UVs (n, 2) on ``rays`` (NaN where the ray meets no relief)."""
    uv, hit = cast_bilinear(relief(), np.broadcast_to(rays.origin, rays.directions.shape), rays.directions,
                            depth=DEPTH, plane=TILE, wrap=True, extent=EXTENT)
    uv = np.where(hit[:, None], uv, np.nan)
    return uv


def picture(uv):
    """The relief's height read at ``uv`` (n, 2), NaN kept: what a texture mapped by it shows."""
    out = np.full(len(uv), np.nan)
    ok = np.isfinite(uv).all(-1)
    out[ok] = sampler(relief())(uv[ok].astype(np.float32))
    return out


# materials ------------------------------------------------------------------------------------------
def node_material(plane, height, variant, values, *, branches=False, refinement="secant"):
    """The node group of ``variant`` on ``plane``, emitting its UV; returns its Group node."""
    from .. import render
    from ...node_groups import pom as builder
    from .pom import _early_out_material, _traced_material

    lod = "depth" if variant.startswith("depth") else variant
    stops = builder.early_out_stops(STEPS) if branches else ()
    group = builder.ensure(height, name=f"LOD bench {lod}{' branches' if branches else ''}", max_steps=STEPS,
                           refinement=refinement, refine_steps=SECANT, lod=lod, interpolation="Linear", stops=stops)
    _, tree, emission = render.emission_material(f"nodes {variant}", obj=plane)
    node = builder.node(tree, group)
    for key, value in {"Depth": DEPTH, "Min Steps": MIN_STEPS, **values}.items():
        node.inputs[key].default_value = value
    if lod.startswith("footprint"):
        for key in (core.TILE_U.name, core.TILE_V.name):
            node.inputs[key].default_value = TILE
        import bpy

        builder.drive_pixel_size(node, bpy.context.scene)
    if stops:
        _early_out_material(tree, emission, node, stops)
    else:
        _traced_material(tree, emission, node.outputs["UV"], node.outputs["Alpha"])
    return node


def osl_material(plane, height, variant, values, *, refinement="secant"):
    from .. import render
    from ...node_groups import pom as builder
    from .pom import _traced_material

    _, tree, emission = render.emission_material(f"osl {variant}", obj=plane)
    script = builder.osl_script_node(tree, image=height)
    uv = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uv.outputs["UV"], script.inputs["UV"])
    names = {param.name: param.osl for param in core.PARAMS}
    settings = {"Interpolation": "linear", "Depth": DEPTH, "MinSteps": MIN_STEPS, "MaxSteps": STEPS,
                "Refinement": core.REFINEMENTS.index(refinement), "RefineSteps": SECANT, "NormalScheme": "none",
                "LOD": OSL_LOD[variant], **{names[key]: value for key, value in values.items()}}
    for key, value in settings.items():
        script.inputs[key].default_value = value
    _traced_material(tree, emission, script.outputs["TracedUV"], script.outputs["Alpha"])


def plain_material(plane):
    from .. import render

    material, tree, emission = render.emission_material("plain UV", obj=plane)
    uv = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uv.outputs["UV"], emission.inputs["Color"])
    return material


# metrics --------------------------------------------------------------------------------------------
def _spread(prefix, error):
    return {f"{prefix}_p95": float(np.percentile(error, 95)), f"{prefix}_p99": float(np.percentile(error, 99)),
            f"{prefix}_max": float(error.max())}


class Judge:
    """The truth of the scene, computed once: per-sample at the pixel centres, footprint-averaged
    over the supersampled rays."""

    def __init__(self, camera, resolution, quick):
        self.camera, self.resolution = camera, resolution
        self.centres = Rays(camera, resolution)
        self.centre_truth = truth(self.centres)
        width, height = resolution
        texels = exact_footprint(self.centres).reshape(height, width)
        row_max = np.nan_to_num(np.where(self.centres.covered.reshape(height, width), texels, 0)).max(1)
        most = SUPERSAMPLES_MAX // 2 if quick else SUPERSAMPLES_MAX
        self.per_row = np.clip(np.ceil(row_max), SUPERSAMPLES_MIN, most).astype(int)
        start = time.perf_counter()
        self.samples = Rays(camera, resolution, self.per_row)
        self.sample_truth = truth(self.samples)
        self.truth_seconds = time.perf_counter() - start
        self.mean_truth = self.samples.mean(picture(self.sample_truth))
        self.full = self.samples.full() & np.isfinite(self.mean_truth)
        centre_ok = self.centres.covered & np.isfinite(self.centre_truth).all(-1)
        self.centre_ok = centre_ok & self.full
        coarse = Rays(camera, resolution, np.maximum(self.per_row // 2, 1))  # the truth's own error
        coarse_mean = coarse.mean(picture(truth(coarse)))
        self.own_error = _spread("footprint_image_error", np.abs(coarse_mean - self.mean_truth)[
            self.full & np.isfinite(coarse_mean)])

    def per_sample(self, uv):
        """Per-sample metrics of traced UVs (H·W, 2) at the pixel centres."""
        ok = self.centre_ok & np.isfinite(uv).all(-1)
        error = np.linalg.norm(uv[ok] - self.centre_truth[ok], axis=-1) * TEXELS
        image = np.abs(picture(uv[ok]) - picture(self.centre_truth[ok]))
        return {**_spread("uv_error_texels", error), **_spread("image_error", image),
                "nan_pixels": int(self.centre_ok.sum() - ok.sum())}

    def averaged(self, sample_uv):
        """Footprint-averaged picture error of traced UVs on the supersampled rays."""
        mean = self.samples.mean(picture(sample_uv))
        ok = self.full & np.isfinite(mean)
        return _spread("footprint_image_error", np.abs(mean[ok] - self.mean_truth[ok]))


def render_uv(resolution, *, osl=False):
    """The exact-mode render's emitted UV, (H·W, 2), NaN where transparent."""
    from .. import render

    result = render.render(resolution=resolution, osl=osl)
    uv = result.rgb[..., :2].reshape(-1, 2).astype(np.float64)
    return np.where((result.alpha.reshape(-1) > 0.5)[:, None], uv, np.nan)


def timed_in_rounds(plane, built, resolution, repeat, samples):
    """{(variant, backend): seconds}: the best of ``repeat`` renders of each material of ``built``
    ((backend, variant, osl, material, …) tuples) at ``samples`` samples, in rounds (each once a
    round, the first round a warm-up), so that a load on the machine weighs on all alike."""
    from .. import render

    best = {}
    for round_ in range(repeat + 1):
        for backend, name, osl, material, *_ in built:
            plane.data.materials.clear()
            plane.data.materials.append(material)
            start = time.perf_counter()
            render.render(resolution=resolution, osl=osl, exact=False, samples=samples)
            if round_:
                best[name, backend] = min(best.get((name, backend), float("inf")), time.perf_counter() - start)
    return best


def driver_row(plane, height, camera, resolution):
    """Milliseconds per scene update after a lens change with ``DRIVEN_NODES`` driven LOD Pixel
    Size inputs and with none; and whether the driver reads the camera right."""
    import bpy

    from .. import render
    from ...node_groups import pom as builder

    values = lod_values("footprint", camera, resolution)
    node = node_material(plane, height, "footprint", values)
    tree = node.id_data
    nodes = [node] + [builder.node(tree, node.node_tree) for _ in range(DRIVEN_NODES - 1)]
    for extra in nodes[1:]:
        builder.drive_pixel_size(extra, bpy.context.scene)
    render.configure(resolution=resolution)
    scene = bpy.context.scene
    lens = camera.data.angle

    def updates():  # the user turns the lens: the drivers read the camera again
        for step in range(20):
            camera.data.angle = lens * (1 + 0.01 * (step % 2))
            bpy.context.view_layer.update()
        camera.data.angle = lens
        bpy.context.view_layer.update()

    driven, _ = timed(updates, repeat=5)
    reads = node.inputs[core.LOD_PIXEL_SIZE.name].default_value
    for extra in nodes:
        extra.inputs[core.LOD_PIXEL_SIZE.name].driver_remove("default_value")
    plain, _ = timed(updates, repeat=5)
    expected = builder.pixel_size(camera, scene)
    return row("blender", "driver", {"driven_nodes": DRIVEN_NODES, "updates": 20},
               {"driven_ms_per_update": driven / 20 * 1000, "undriven_ms_per_update": plain / 20 * 1000,
                "driver_pixel_size_error": abs(reads - expected) / expected}, driven / 20)


def sweep_rows(judge, base):
    """numpy rows: the footprint-averaged picture error of footprint LOD by LOD Footprint Start
    (``SWEEP_STARTS``, Length 3 × Start), with the share of pixels it fades at all."""
    rays = judge.samples
    for start in SWEEP_STARTS:
        values = {core.LOD_TEXELS.name: float(TEXELS), core.LOD_FOOTPRINT_START.name: start,
                  core.LOD_FOOTPRINT_LENGTH.name: 3 * start}
        begin = time.perf_counter()
        averaged = judge.averaged(numpy_trace(rays, "footprint", values))
        faded = rays.mean((node_footprint(rays) > start).astype(float))[judge.full] > 0
        yield row("numpy", f"footprint from {start:g}", {**base, "lod": "footprint", **values},
                  {**averaged, "share_faded": float(faded.mean())}, time.perf_counter() - begin)


def rows(quick):
    import tempfile
    from pathlib import Path

    import bpy

    from ..exr import write_exr

    resolution = QUICK_RESOLUTION if quick else RESOLUTION
    repeat = 1 if quick else REPEAT
    samples = QUICK_SAMPLES if quick else SAMPLES
    with tempfile.TemporaryDirectory(prefix="bumpkit-lod-bench-") as folder:
        path = str(Path(folder) / "fbm64.exr")
        write_exr(path, {"Y": relief()})
        plane, camera, height = build_scene(path)
        from .. import render

        render.configure(resolution=resolution)
        judge = Judge(camera, resolution, quick)
        base = {"resolution": list(resolution), "texels": TEXELS, "steps": STEPS, "samples": samples}
        yield row("truth", "exact cast", {**base, "rays": int(len(judge.samples.x)),
                                          "supersamples": [int(judge.per_row.min()), int(judge.per_row.max())]},
                  {"pixels": int(judge.full.sum()), **judge.own_error}, judge.truth_seconds)
        fp_exact, ok = exact_footprint(judge.centres), judge.centre_ok
        ratio, osl_ratio = (estimate(judge.centres)[ok] / fp_exact[ok] for estimate in (node_footprint, cycles_footprint))
        yield row("numpy", "footprint estimate", base,
                  {"footprint_ratio_min": float(ratio.min()), "footprint_ratio_max": float(ratio.max()),
                   "osl_footprint_ratio_min": float(osl_ratio.min()), "osl_footprint_ratio_max": float(osl_ratio.max()),
                   "footprint_texels_median": float(np.median(fp_exact[ok])),
                   "footprint_texels_max": float(fp_exact[ok].max()),
                   "share_under_1_texel": float((fp_exact[ok] < 1).mean()),
                   "share_over_4_texels": float((fp_exact[ok] > 4).mean())}, 0.0)
        built = [("nodes", "plain UV", False, plain_material(plane), base, {})]
        for backend in ("nodes", "osl"):
            for variant in VARIANTS:
                values = lod_values(variant, camera, resolution)
                for branches in ((False, True) if backend == "nodes" and variant in BRANCHED else (False,)):
                    if backend == "nodes":
                        node_material(plane, height, variant, values, branches=branches)
                    else:
                        osl_material(plane, height, variant, values)
                    osl = backend == "osl"
                    rendered = render_uv(resolution, osl=osl)
                    mirror = numpy_trace(judge.centres, variant, values, backend=backend)
                    both = ok & np.isfinite(rendered).all(-1)
                    agreement = np.linalg.norm(rendered[both] - mirror[both], axis=-1) * TEXELS
                    start = time.perf_counter()
                    averaged = judge.averaged(numpy_trace(judge.samples, variant, values, backend=backend))
                    measured = {**judge.per_sample(rendered), **averaged,
                                "vs_numpy_uv_texels_max": float(agreement.max()),
                                "vs_numpy_uv_texels_p99": float(np.percentile(agreement, 99)),
                                "numpy_footprint_seconds": time.perf_counter() - start}
                    built.append((backend, variant + (" branches" if branches else ""), osl, plane.active_material,
                                  {**base, "lod": variant, **values, "branches": branches}, measured))
        best = timed_in_rounds(plane, built, resolution, repeat, samples)
        for backend, name, _, _, params, measured in built:
            yield row(backend, name, {**params, "timing": f"best of {repeat}, in rounds"}, measured, best[name, backend])
        yield from sweep_rows(judge, base)
        if PICTURE is not None:
            write_picture(judge, camera, resolution, PICTURE)
        yield driver_row(plane, height, camera, resolution)
        for image in list(bpy.data.images):
            if image.filepath == path:
                bpy.data.images.remove(image)


PICTURE = None  # a path: rows() also saves the scene's picture there (PNG)


def write_picture(judge, camera, resolution, path):
    """The footprint-averaged picture (the relief's height at the traced UV), top to bottom: the
    truth, no LOD, footprint LOD at its defaults (numpy mirrors of the node group)."""
    from ..pngio import write_png

    width, height = resolution
    strips = [judge.mean_truth]
    for variant in ("off", "footprint"):
        uv = numpy_trace(judge.samples, variant, lod_values(variant, camera, resolution))
        strips.append(judge.samples.mean(picture(uv)))
    image = np.concatenate([np.nan_to_num(strip).reshape(height, width) for strip in strips], 0)
    write_png(path, np.repeat(image[..., None], 3, -1))


# tables ---------------------------------------------------------------------------------------------
def _find(report, backend, variant):
    return next((r for r in report["rows"] if r["backend"] == backend and r["variant"] == variant), None)


def readme_tables(report):
    """{"variants": per backend and LOD variant, the render time over no LOD's and the errors;
    "scene": the footprint's spread and the node group's estimate against the exact one}."""
    lines = []
    for backend in ("nodes", "osl"):
        off = _find(report, backend, "off")
        plain = _find(report, "nodes", "plain UV")["seconds"]
        for r in (x for x in report["rows"] if x["backend"] == backend):
            m = r["metrics"]
            if "image_error_p99" not in m:
                continue
            tracing = f'{(r["seconds"] - plain) / (off["seconds"] - plain):.2f}' if off["seconds"] > plain else "-"
            lines.append([backend, r["variant"], f'{r["seconds"]:.3g}', f'{r["seconds"] / off["seconds"]:.2f}', tracing,
                          " / ".join(figure(m[f"uv_error_texels_{k}"]) for k in ("p95", "p99", "max")),
                          " / ".join(figure(m[f"image_error_{k}"]) for k in ("p95", "p99", "max")),
                          " / ".join(figure(m[f"footprint_image_error_{k}"]) for k in ("p95", "p99", "max")),
                          figure(m["vs_numpy_uv_texels_max"])])
    header = ["backend", "LOD", "s", "s / no LOD", "tracing s / no LOD's", "UV error texels p95 / p99 / max",
              "picture error p95 / p99 / max", "footprint-averaged picture error p95 / p99 / max",
              "render vs numpy mirror, texels max"]
    estimate = _find(report, "numpy", "footprint estimate")["metrics"]
    driver = _find(report, "blender", "driver")["metrics"]
    scene = markdown_table(
        ["footprint texels median / max", "pixels under 1 / over 4 texels", "node estimate / exact, min … max",
         "OSL (Cycles' differentials) / exact, min … max",
         "scene update ms, 64 driven nodes / none", "plain UV s"],
        [[f'{figure(estimate["footprint_texels_median"])} / {figure(estimate["footprint_texels_max"])}',
          f'{100 * estimate["share_under_1_texel"]:.0f} % / {100 * estimate["share_over_4_texels"]:.0f} %',
          f'{figure(estimate["footprint_ratio_min"])} … {figure(estimate["footprint_ratio_max"])}',
          f'{figure(estimate["osl_footprint_ratio_min"])} … {figure(estimate["osl_footprint_ratio_max"])}',
          f'{figure(driver["driven_ms_per_update"])} / {figure(driver["undriven_ms_per_update"])}',
          f'{_find(report, "nodes", "plain UV")["seconds"]:.3g}']])
    sweep = [[f'{r["params"][core.LOD_FOOTPRINT_START.name]:g} → {r["params"][core.LOD_FOOTPRINT_START.name] * 4:g}',
              f'{100 * r["metrics"]["share_faded"]:.0f} %',
              " / ".join(figure(r["metrics"][f"footprint_image_error_{k}"]) for k in ("p95", "p99", "max"))]
             for r in report["rows"] if r["variant"].startswith("footprint from")]
    truth = _find(report, "truth", "exact cast")["metrics"]
    sweep.append(["truth's own error (half the supersamples)", "-",
                  " / ".join(figure(truth[f"footprint_image_error_{k}"]) for k in ("p95", "p99", "max"))])
    return {"variants": markdown_table(header, lines), "scene": scene,
            "sweep": markdown_table(["fade over texels per pixel", "pixels faded", "footprint-averaged picture error "
                                     "p95 / p99 / max"], sweep)}
