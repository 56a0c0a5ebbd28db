# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the height-field normals: each scheme and Blender's Bump node against the analytic
normals of a smooth field and of a hard-edged one, against seconds.

Both fields are sampled into an R×R height image (texel centres) and read back by every
backend from that image: numpy (``normal_map``), the node builder (Cycles, exact mode,
Closest sampling), the OSL script (Cycles, the image as an EXR file) and Blender's Bump node (backend ``blender``, the same image with Linear
interpolation, Distance matching the relief). The truth is the analytic normal of
``z = strength · h(u, v)`` at the pixel centres (strength in UV units).

- smooth: ``h = 0.5 + 0.5·sin(2πu)·sin(2πv)`` (tiles; read with wrap-around);
- hard: a frustum ``h = clip(1.5 − 4·max(|u − ½|, |v − ½|), 0, 1)``: flat top, four planar
  slopes, flat ground, with creases where the analytic normal jumps. Its rows also report
  ``edge_angle_error_deg_mean`` / ``_p95`` over the pixels within one texel of a crease
  (most pixels are planar, where every scheme is exact, so its overall p95 hides the edges).

Render rows time a whole Cycles render of an R×R image in exact mode (median); compare them as
ratios within one run.
"""

import os
import tempfile

import numpy as np

from . import figure, markdown_table, row, timed
from ..core import normals
from ..exr import write_exr

ERROR_METRIC = "angle_error_deg_mean"  # the hard field's p95 is 0: most of it is planar
RESOLUTION = (256, 256)
QUICK_RESOLUTION = (64, 64)
STRENGTH = 0.05  # UV units


def smooth_field(size):
    """(height (size, size), dh/du, dh/dv), row 0 at the top, at the texel centres."""
    x = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(x, x[::-1])
    s, c = np.sin(2 * np.pi * u), np.sin(2 * np.pi * v)
    h = 0.5 + 0.5 * s * c
    du = np.pi * np.cos(2 * np.pi * u) * c
    dv = np.pi * s * np.cos(2 * np.pi * v)
    return h.astype(np.float32), du, dv


def hard_field(size):
    x = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(x, x[::-1])
    a, b = u - 0.5, v - 0.5
    m = np.maximum(np.abs(a), np.abs(b))
    raw = 1.5 - 4 * m
    h = np.clip(raw, 0, 1)
    sloped = (raw > 0) & (raw < 1)
    along_u = np.abs(a) >= np.abs(b)
    du = np.where(sloped & along_u, -4 * np.sign(a), 0.0)
    dv = np.where(sloped & ~along_u, -4 * np.sign(b), 0.0)
    return h.astype(np.float32), du, dv


FIELDS = {"smooth": (smooth_field, True), "hard": (hard_field, False)}


def edge_mask(dh_du, dh_dv):
    """Pixels within one texel of a crease of a piecewise-planar field: their 3×3 neighbourhood
    holds more than one gradient. ``None`` for a smooth field (no such pixels or all of them)."""
    mask = np.zeros(dh_du.shape, bool)
    for field in (dh_du, dh_dv):
        padded = np.pad(field, 1, mode="edge")
        rows, cols = field.shape
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                mask |= np.abs(padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols] - field) > 1e-9
    return mask if mask.any() and not mask.all() else None


def angle_metrics(normal, truth, edges=None):
    """Mean, p95 and max angle (degrees) and NaN pixels; with ``edges`` also the mean and p95
    over those pixels alone (``edge_angle_error_deg_*``)."""
    angle = normals.angle_deg(normal, truth)
    bad = ~np.isfinite(angle)
    metrics = {}
    for prefix, selection in (("", ~bad), ("edge_", None if edges is None else edges & ~bad)):
        if selection is None:
            continue
        good = angle[selection]
        metrics[f"{prefix}angle_error_deg_mean"] = float(good.mean()) if good.size else 180.0
        metrics[f"{prefix}angle_error_deg_p95"] = float(np.percentile(good, 95)) if good.size else 180.0
    metrics["angle_error_deg_max"] = float(angle[~bad].max()) if (~bad).any() else 180.0
    metrics["nan_pixels"] = int(bad.sum())
    return metrics


def _image(h):
    import bpy

    size = h.shape[0]
    image = bpy.data.images.new("Bench height", size, size, float_buffer=True, alpha=False)
    image.colorspace_settings.name = "Non-Color"
    rgba = np.ones((size, size, 4), np.float32)
    rgba[..., :3] = h[..., None]
    image.pixels.foreach_set(rgba[::-1].ravel())
    return image


def _render_scene(h, wrap, build):
    """A UV plane whose material emits ``build(g, uv, image)`` (a vector S) as the AOV "n"."""
    from .. import render
    from ...node_groups.graph import Graph

    render.reset()
    image = _image(h)
    plane = render.uv_plane(size=2.0)
    _, tree, _ = render.emission_material(obj=plane)
    g = Graph(tree)
    uv = g.out(g.node("ShaderNodeTexCoord"), "UV")
    render.aov_output(tree, build(g, uv, image, "REPEAT" if wrap else "EXTEND").socket, "n")
    render.camera_ortho(scale=2.0)


def _nodes_builder(scheme, size):
    from ...node_groups.normals import normal_from_height

    def build(g, uv, image, extension):
        def sample(q):
            return g.image(image, q, interpolation="Closest", extension=extension).x
        return normal_from_height(g, sample, uv, scheme=scheme, texel=(1 / size, 1 / size), strength=STRENGTH)
    return build


def _bump_builder(g, uv, image, extension):
    """Blender's Bump node on the image (Linear): the plane is 2 units wide, so the relief
    ``strength`` in UV units is a Distance of 2·strength scene units."""
    height = g.image(image, uv, interpolation="Linear", extension=extension)
    node = g.node("ShaderNodeBump", {"Height": height.x, "Distance": 2.0 * STRENGTH, "Strength": 1.0})
    return g.out(node, "Normal")


def _osl_scene(path, scheme, size, wrap):
    """A UV plane emitting the OSL script's normal (OSL writes no AOVs)."""
    from .. import render
    from ...node_groups.normals import osl_normal_node

    render.reset()
    plane = render.uv_plane(size=2.0)
    _, tree, emission = render.emission_material(obj=plane)
    node = osl_normal_node(tree, path, scheme=scheme, strength=STRENGTH, texel=(1 / size, 1 / size), wrap=wrap)
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], node.inputs["UV"])
    tree.links.new(node.outputs["Normal"], emission.inputs["Color"])
    render.camera_ortho(scale=2.0)


def rows(quick):
    from .. import render

    size = (QUICK_RESOLUTION if quick else RESOLUTION)[0]
    repeat = 3 if quick else 5
    for field, (make, wrap) in FIELDS.items():
        h, dh_du, dh_dv = make(size)
        truth = normals.normal_from_gradient(dh_du, dh_dv, STRENGTH)
        edges = edge_mask(dh_du, dh_dv)
        base = {"field": field, "resolution": size, "strength_uv": STRENGTH}
        for scheme in normals.SCHEMES:
            seconds, n = timed(lambda: normals.normal_map(h, scheme=scheme, strength=STRENGTH, wrap=wrap,
                                                          texel_size=(1 / size, 1 / size)), repeat=repeat)
            yield row("numpy", f"scheme {scheme}, {field}", dict(base, scheme=str(scheme)), angle_metrics(n, truth, edges),
                      seconds)
        renders = [(f"scheme {s}, {field}", "nodes", _nodes_builder(s, size), str(s)) for s in normals.SCHEMES]
        renders.append((f"bump node, {field}", "blender", _bump_builder, "bump"))
        for variant, backend, build, scheme in renders:
            _render_scene(h, wrap, build)
            options = dict(aovs={"n": "COLOR"}, resolution=(size, size), exact=True)
            seconds, result = timed(lambda: render.render(**options), repeat=repeat)
            yield row(backend, variant, dict(base, scheme=scheme, engine="cycles"),
                      angle_metrics(result.aovs["n"], truth, edges), seconds)
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "height.exr")
            write_exr(path, {"Y": h})
            for scheme in normals.SCHEMES:
                _osl_scene(path, scheme, size, wrap)
                options = dict(resolution=(size, size), exact=True, osl=True)
                seconds, result = timed(lambda: render.render(**options), repeat=repeat)
                yield row("osl", f"scheme {scheme}, {field}", dict(base, scheme=str(scheme), engine="cycles"),
                          angle_metrics(result.rgb, truth, edges), seconds)


def readme_tables(report):
    """{name: markdown table} of the README (block ``bench:normals-NAME``), from a report of this
    bench: the numpy rows (nodes and OSL give their errors) and Blender's Bump node."""
    def find(field, scheme):
        return next(r["metrics"] for r in report["rows"] if r["backend"] in ("numpy", "blender")
                    and r["params"]["field"] == field and r["params"]["scheme"] == scheme)

    schemes = list(dict.fromkeys(r["params"]["scheme"] for r in report["rows"] if r["backend"] == "numpy"))
    lines = []
    for scheme in schemes + ["bump"]:
        smooth, hard = find("smooth", scheme), find("hard", scheme)
        lines.append(["Blender's Bump node" if scheme == "bump" else scheme,
                      f'{figure(smooth["angle_error_deg_mean"])} / {figure(smooth["angle_error_deg_p95"])}',
                      figure(hard["angle_error_deg_mean"]),
                      f'{figure(hard["edge_angle_error_deg_mean"])} / {figure(hard["edge_angle_error_deg_p95"])}'])
    return {"schemes": markdown_table(["scheme", "smooth field mean / p95 °", "hard-edged field mean °",
                                       "near creases mean / p95 °"], lines)}
