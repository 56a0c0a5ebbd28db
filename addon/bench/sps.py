# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of SubPixelSurface: error against run time for N normals per shading point.

Scenes: a UV sphere (and, in the full run, a UV cylinder) lit by one sun over a black world,
rendered by Cycles in exact mode (one pixel-centre ray per pixel). With a delta light and
nothing to bounce off, a pixel is the deterministic sum of its closures: no sampling noise,
so the error is the SPS estimate's own error. A third scene (``lighting: sun+environment``)
adds an environment map (a sky gradient with a bright window) to the sun: it needs
ENVIRONMENT_SAMPLES samples per pixel and its error includes sampling noise, which each row
reports as ``noise_rel_rmse`` (rel_rmse between two renders with different seeds, /√2); the
reference's passes use different seeds, so its own noise is that /√40.

The converged reference (backend ``truth``) is the OSL script with many normals per shading
point: Cycles keeps at most 64 closures per point, so it is the mean of renders of 27
normals each (patch copies 0-2, 3-5, …), which is the mixture of all of them exactly, as a
pixel is linear in its closure weights. The patch copies are independent draws, so the
reference converges as 1/√(normals): in the sun scenes it has 8640 normals (320 passes) and
the 1080-normal mean of its first 40 passes is measured against it (row ``osl-reference-1080``,
the reference's own error); the sun + environment scene, whose sampling noise dominates,
keeps 1080. Rows: the node group (``nodes``) at N = 3, 6, … 24 and a least-squares fit of
log rel_rmse against log N (row ``rel_rmse-fit``, ``exponent`` −0.5 for independent
normals), the OSL script (``osl``) at N = 3, 9, 24; the plain Principled BSDF (the cost
floor) and a Principled BSDF with anisotropy fitted to the patch's slope spread (a look
comparison, not a target).

``rel_rmse`` = RMSE(image − reference) / mean(reference), over the pixels the object covers;
``rel_rmse_4px_blocks`` the same of 4 × 4 pixel means (the look at a coarser scale).
"""

import math

import numpy as np

from . import figure, markdown_table, row, timed

ERROR_METRIC = "rel_rmse"
RESOLUTION = (48, 48)
QUICK_RESOLUTION = (32, 32)
REFERENCE_PASSES = 40  # 1080 normals
LARGE_REFERENCE_PASSES = 320  # 8640 normals (sun scenes)
QUICK_LARGE_REFERENCE_PASSES = 60
REFERENCE_PER_PASS = 27
NODE_SAMPLES = (3, 6, 9, 12, 15, 18, 21, 24)
OSL_SAMPLES = (3, 9, 24)
VALUES = {"Repeat": 200.0, "Stretch": 0.05, "Strength": 1.0, "Angle": 30.0, "Roughness": 0.25,
          "Metallic": 1.0, "Specular": 0.5}
COLOR = (0.9, 0.75, 0.55)
ENVIRONMENT_SAMPLES = 16
ENVIRONMENT_SIZE = (64, 32)


def environment_pixels(width=ENVIRONMENT_SIZE[0], height=ENVIRONMENT_SIZE[1]):
    """A sky for the environment scene, (height, width, 4) float32, row 0 at the bottom:
    dark ground, a blue gradient above the horizon and a bright window (azimuth 90-120°,
    elevation 20-45°) for visible glossy highlights."""
    elevation = ((np.arange(height) + 0.5) / height - 0.5) * 180.0
    azimuth = ((np.arange(width) + 0.5) / width) * 360.0
    az, el = np.meshgrid(azimuth, elevation)
    sky = np.clip(el / 90.0, 0.0, 1.0)[..., None]
    rgb = np.where(el[..., None] > 0, 0.15 + sky * np.array([0.05, 0.15, 0.45]), np.array([0.05, 0.04, 0.03]))
    window = (az > 90) & (az < 120) & (el > 20) & (el < 45)
    rgb = np.where(window[..., None], 4.0, rgb)
    return np.concatenate([rgb, np.ones(rgb.shape[:-1] + (1,))], -1).astype(np.float32)


def _environment():
    """The sky of :func:`environment_pixels` as the world (an in-memory float image)."""
    import bpy

    from .. import render

    world = render.world_color((0.0, 0.0, 0.0))
    tree = world.node_tree
    background = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground")
    image = bpy.data.images.new("SPS bench sky", *ENVIRONMENT_SIZE, float_buffer=True)
    image.pixels.foreach_set(environment_pixels().ravel())
    texture = tree.nodes.new("ShaderNodeTexEnvironment")
    texture.image = image
    tree.links.new(texture.outputs["Color"], background.inputs["Color"])


def _scene(shape, lighting="sun"):
    import bpy

    from .. import render

    render.reset()
    if shape == "sphere":
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.0)
    else:
        bpy.ops.mesh.primitive_cylinder_add(vertices=48, radius=0.8, depth=1.6, rotation=(1.2, 0.0, 0.3))
    obj = bpy.context.active_object
    obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
    render.camera_perspective(35.0, azimuth_deg=-70.0, distance=4.5, fov_deg=35.0)
    render.sun((-0.5, 0.6, -0.6), strength=4.0)
    if lighting == "sun":
        render.world_color((0.0, 0.0, 0.0))
    else:
        _environment()
        bpy.context.scene.cycles.use_animated_seed = True  # the frame picks the seed
    return obj


def _material(obj, name):
    from .. import compat

    material = compat.new_material(name)
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return tree, output


def _nodes_material(obj, samples):
    from ...node_groups import sps

    tree, output = _material(obj, f"SPS nodes {samples}")
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = sps.ensure(samples=samples, name=f"Bumpkit SPS bench {samples}")
    for key, value in VALUES.items():
        node.inputs[key].default_value = value
    node.inputs["Color"].default_value = (*COLOR, 1.0)
    tree.links.new(node.outputs["Shader"], output.inputs["Surface"])


def _osl_material(obj, samples, first_copy=0):
    from .. import osl_support

    tree, output = _material(obj, "SPS osl")
    node = osl_support.script_node(tree, osl_support.osl_source("sps"), name="sps", text_name="sps.osl")
    tree.links.new(tree.nodes.new("ShaderNodeUVMap").outputs["UV"], node.inputs["UV"])
    tangent = tree.nodes.new("ShaderNodeTangent")
    tangent.direction_type = "UV_MAP"
    tree.links.new(tangent.outputs["Tangent"], node.inputs["Tangent"])
    for key, value in VALUES.items():
        node.inputs[key].default_value = value
    node.inputs["Color"].default_value = (*COLOR, 1.0)
    node.inputs["Samples"].default_value = samples
    node.inputs["FirstCopy"].default_value = first_copy
    tree.links.new(node.outputs["BSDF"], output.inputs["Surface"])
    return node


def fitted_anisotropy(samples=1080, points=4000, seed=0):
    """Principled (roughness, anisotropic) whose GGX lobe has the patch's slope spread.

    α per axis from the roughness and the RMS slope σ (Beckmann-like: σ² = α²/2):
    α² = r⁴ + 2σ²; then Principled's α_x = r²/√(1 − 0.9a), α_y = r²·√(1 − 0.9a) solved for
    (r, a), with the tangent across the brush (the wider axis).
    """
    from ..core import sps as core

    rng = np.random.default_rng(seed)
    uv = rng.random((points, 2)).astype(np.float32)
    spec, _ = core.sps_normals(uv, samples=samples, repeat=VALUES["Repeat"], stretch=VALUES["Stretch"],
                               strength=VALUES["Strength"])
    along, across = core.slope_spread(spec)
    base = VALUES["Roughness"] ** 2
    alpha_wide = math.sqrt(base**2 + 2 * across**2)
    alpha_narrow = math.sqrt(base**2 + 2 * along**2)
    roughness = (alpha_wide * alpha_narrow) ** 0.25
    anisotropic = (1.0 - alpha_narrow / alpha_wide) / 0.9
    return roughness, min(max(anisotropic, 0.0), 1.0), (along, across)


def _principled_material(obj, fitted):
    tree, output = _material(obj, "Principled")
    node = tree.nodes.new("ShaderNodeBsdfPrincipled")
    node.inputs["Base Color"].default_value = (*COLOR, 1.0)
    node.inputs["Metallic"].default_value = VALUES["Metallic"]
    node.inputs["Roughness"].default_value = VALUES["Roughness"]
    params = {}
    if fitted:
        roughness, anisotropic, spread = fitted_anisotropy()
        node.inputs["Roughness"].default_value = roughness
        name = "Anisotropic" if "Anisotropic" in node.inputs else "Specular Anisotropic"
        node.inputs[name].default_value = anisotropic
        rotation = "Anisotropic Rotation"
        node.inputs[rotation].default_value = (0.25 + VALUES["Angle"] / 360.0) % 1.0  # across the brush
        tangent = tree.nodes.new("ShaderNodeTangent")
        tangent.direction_type = "UV_MAP"
        tree.links.new(tangent.outputs["Tangent"], node.inputs["Tangent"])
        params = {"roughness": round(roughness, 4), "anisotropic": round(anisotropic, 4),
                  "slope_rms_along": round(spread[0], 4), "slope_rms_across": round(spread[1], 4)}
    tree.links.new(node.outputs[0], output.inputs["Surface"])
    return params


def rel_rmse(image, reference, mask):
    """RMSE of (image − reference) over ``mask`` divided by the reference's mean there."""
    diff = (np.asarray(image, np.float64) - reference)[mask]
    return float(np.sqrt(np.mean(diff**2)) / max(float(reference[mask].mean()), 1e-12))


def rel_rmse_blocks(image, reference, mask, block=4):
    """:func:`rel_rmse` of ``block`` × ``block`` pixel means (blocks fully on the object).

    SPS is a per-pixel estimate: its pixels scatter around the converged look. Block means
    show whether the *look* at a coarser scale converges, apart from that per-pixel scatter.
    """
    h, w = (mask.shape[0] // block) * block, (mask.shape[1] // block) * block

    def blocks(x):
        x = np.asarray(x, np.float64)[:h, :w]
        return x.reshape(h // block, block, w // block, block, *x.shape[2:]).mean(axis=(1, 3))

    full = blocks(mask.astype(np.float64)) == 1.0
    if not full.any():
        return 0.0
    return rel_rmse(blocks(image), blocks(reference), full)


def _render(resolution, osl=False, samples=None, frame=1):
    import bpy

    from .. import render

    bpy.context.scene.frame_set(frame)
    return render.render(resolution=resolution, osl=osl, samples=samples)


def _nan_pixels(rgb):
    return int(np.isnan(np.asarray(rgb)).any(-1).sum())


def power_law_exponent(counts, errors):
    """Slope of log(error) against log(count) by least squares (−0.5 for independent samples)."""
    return float(np.polyfit(np.log(np.asarray(counts, np.float64)), np.log(np.asarray(errors, np.float64)), 1)[0])


def _reference(node, resolution, samples, passes):
    """Mean of OSL renders of REFERENCE_PER_PASS normals (copies 3p … 3p + 2), p < ``passes``.

    Returns (mean of the first REFERENCE_PASSES passes, mean of all, alpha, NaN mask, seconds).
    """
    total, seconds, nan, first = None, 0.0, np.zeros(resolution[::-1], bool), None
    for p in range(passes):
        node.inputs["FirstCopy"].default_value = 3 * p
        result = _render(resolution, osl=True, samples=samples, frame=p + 1)
        seconds += result.seconds
        nan |= np.isnan(result.rgb).any(-1)
        total = result.rgb.astype(np.float64) if total is None else total + result.rgb
        if p + 1 == REFERENCE_PASSES:
            first = np.nan_to_num(total / REFERENCE_PASSES)
    return first, np.nan_to_num(total / passes), result.alpha, nan, seconds


def rows(quick):
    resolution = QUICK_RESOLUTION if quick else RESOLUTION
    scenes = [("sphere", "sun")] if quick else [("sphere", "sun"), ("cylinder", "sun"), ("sphere", "sun+environment")]
    repeat = 2 if quick else 3
    large_passes = QUICK_LARGE_REFERENCE_PASSES if quick else LARGE_REFERENCE_PASSES
    for shape, lighting in scenes:
        obj = _scene(shape, lighting)
        samples = None if lighting == "sun" else ENVIRONMENT_SAMPLES
        passes = large_passes if lighting == "sun" else REFERENCE_PASSES
        node = _osl_material(obj, REFERENCE_PER_PASS)
        small, reference, alpha, nan, seconds = _reference(node, resolution, samples, passes)
        mask = (alpha > 0.999) & ~nan
        normals = passes * REFERENCE_PER_PASS
        base = {"shape": shape, "lighting": lighting, "resolution": list(resolution),
                "samples_per_pixel": samples or 1, **{k.lower(): v for k, v in VALUES.items()}}
        # no rel_rmse of its own (it is the reference), so the plot shows only what it judges
        yield row("truth", "osl-reference", {**base, "normals": normals}, {"nan_pixels": int(nan.sum())}, seconds)
        if passes > REFERENCE_PASSES:  # the 1080-normal reference against the larger one
            yield row("truth", "osl-reference-1080", {**base, "normals": REFERENCE_PASSES * REFERENCE_PER_PASS},
                      {ERROR_METRIC: rel_rmse(small, reference, mask),
                       "rel_rmse_4px_blocks": rel_rmse_blocks(small, reference, mask)},
                      seconds * REFERENCE_PASSES / passes)

        def measured(backend, variant, params, osl=False):
            frame = passes + 1  # a seed none of the reference passes used
            time, result = timed(lambda: _render(resolution, osl=osl, samples=samples, frame=frame),
                                 repeat=repeat, warmup=1)
            rgb = result.rgb
            metrics = {ERROR_METRIC: rel_rmse(np.nan_to_num(rgb), reference, mask),
                       "rel_rmse_4px_blocks": rel_rmse_blocks(np.nan_to_num(rgb), reference, mask),
                       "nan_pixels": _nan_pixels(rgb)}
            if samples:  # the sampling noise in that error: another seed, same estimate
                other = _render(resolution, osl=osl, samples=samples, frame=frame + 1).rgb
                metrics["noise_rel_rmse"] = rel_rmse(np.nan_to_num(other), np.nan_to_num(rgb), mask) / math.sqrt(2.0)
                metrics["nan_pixels"] += _nan_pixels(other)
            return row(backend, variant, {**base, **params}, metrics, time)

        node_rows = []
        for count in NODE_SAMPLES:
            _nodes_material(obj, count)
            node_rows.append(measured("nodes", "pbr", {"samples": count}))
            yield node_rows[-1]
        counts = [r["params"]["samples"] for r in node_rows]
        yield row("nodes", "rel_rmse-fit", {**base, "samples": f"{counts[0]}-{counts[-1]}"},
                  {"exponent": power_law_exponent(counts, [r["metrics"][ERROR_METRIC] for r in node_rows]),
                   "exponent_4px_blocks": power_law_exponent(
                       counts, [r["metrics"]["rel_rmse_4px_blocks"] for r in node_rows])}, 0.0)
        for count in OSL_SAMPLES:
            _osl_material(obj, count)
            yield measured("osl", "pbr", {"samples": count}, osl=True)
        _principled_material(obj, fitted=False)
        yield measured("blender", "principled-plain", {})
        params = _principled_material(obj, fitted=True)
        yield measured("blender", "principled-aniso-fitted", params)


TABLE_SAMPLES = (3, 6, 9, 12, 24)  # the README's columns of N (every N is in the report)


def _signed(text):
    return text.replace("-", "−")


def readme_tables(report):
    """{name: markdown table} of the README (block ``bench:sps-NAME``), from a report of this bench:
    the node group's rel_rmse per N, its fitted exponent, the Principled rows and the reference's own error."""
    scenes = list(dict.fromkeys((r["params"]["shape"], r["params"]["lighting"]) for r in report["rows"]))

    def find(scene, backend, variant, samples=None):
        return next((r for r in report["rows"] if (r["params"]["shape"], r["params"]["lighting"]) == scene
                     and r["backend"] == backend and r["variant"] == variant
                     and (samples is None or r["params"].get("samples") == samples)), None)

    def cells(scene, metric, exponent):
        def cell(r, key=metric, text=lambda value: f"{value:.2f}"):
            return "–" if r is None or key not in r["metrics"] else _signed(text(r["metrics"][key]))

        return ([cell(find(scene, "nodes", "pbr", n)) for n in TABLE_SAMPLES]
                + [cell(find(scene, "nodes", "rel_rmse-fit"), exponent),
                   cell(find(scene, "blender", "principled-plain")),
                   cell(find(scene, "blender", "principled-aniso-fitted")),
                   cell(find(scene, "truth", "osl-reference-1080"), text=figure)])

    def label(scene):
        shape, lighting = scene
        return f'{shape}, {lighting.replace("+environment", " + sky")}'

    lines = []
    for scene in scenes:
        lines.append([label(scene)] + cells(scene, "rel_rmse", "exponent"))
        if find(scene, "nodes", "pbr", TABLE_SAMPLES[0])["metrics"].get("noise_rel_rmse") is not None:
            noise = cells(scene, "noise_rel_rmse", None)
            noise[len(TABLE_SAMPLES)] = ""  # no fit of the noise
            lines.append([f"sampling noise in that ({label(scene).split(', ')[1]})"] + noise)
    for scene in scenes:
        lines.append([f"4×4-pixel means, {label(scene)}"] + cells(scene, "rel_rmse_4px_blocks", "exponent_4px_blocks"))
    header = (["rel_rmse"] + [f"N = {n}" for n in TABLE_SAMPLES]
              + ["fitted exponent", "Principled", "Principled, fitted anisotropy", "reference's own error"])
    return {"samples": markdown_table(header, lines)}
