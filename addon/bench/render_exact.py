# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the render driver itself: how exact is exact mode, and what does a render cost.

An orthographic camera looks straight down on a UV plane that fills the image; the UV AOV
should equal the pixel centres (i + 0.5) / n, and the AOV "u2" the non-linear u² (both over the
image less a 2 px border, where a wide filter mixes in the background). Rows
compare exact mode with Cycles' default pixel filter (1.5 px Blackman-Harris) at 16 samples;
a symmetric filter averages a linear UV back to the centre, so only u² shows the blur.
"""

import numpy as np

from . import figure, markdown_table, row, timed

ERROR_METRIC = "uv_error_max"
RESOLUTION = None  # per row


def _uv_plane_scene(size):
    from .. import render

    render.reset()
    plane = render.uv_plane(size=2.0)
    _, tree, emission = render.emission_material("UV", obj=plane)
    uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
    tree.links.new(uv, emission.inputs["Color"])
    render.aov_output(tree, uv, "uv")
    u = tree.nodes.new("ShaderNodeSeparateXYZ")
    tree.links.new(uv, u.inputs[0])
    square = tree.nodes.new("ShaderNodeMath")
    square.operation = "MULTIPLY"
    tree.links.new(u.outputs["X"], square.inputs[0])
    tree.links.new(u.outputs["X"], square.inputs[1])
    render.aov_output(tree, square.outputs[0], "u2")
    render.camera_ortho(scale=2.0)
    return size


def u2_error(u2, border=0):
    """Largest |rendered u² − pixel-centre u²|; ``u2`` is (H, W); ``border`` pixels left out."""
    width = u2.shape[1]
    u = (np.arange(width) + 0.5) / width
    error = np.abs(u2 - (u * u)[None, :])
    return float(error[border:error.shape[0] - border, border:width - border].max())


def uv_error(uv, border=0):
    """Largest |rendered UV − pixel-centre UV|; ``uv`` is (H, W, ≥2), row 0 on top.

    ``border`` pixels at the image edge are left out (a wide filter mixes in the background there).
    """
    height, width = uv.shape[:2]
    u = (np.arange(width) + 0.5) / width
    v = ((np.arange(height) + 0.5) / height)[::-1]
    error = np.maximum(np.abs(uv[..., 0] - u[None, :]), np.abs(uv[..., 1] - v[:, None]))
    return float(error[border:height - border, border:width - border].max())


def rows(quick):
    from .. import render

    sizes = (64, 256) if quick else (64, 256, 1024)
    for size in sizes:
        for variant, exact in (("exact", True), ("default-filter", False)):
            _uv_plane_scene(size)
            samples = 1 if exact else 16
            options = dict(aovs={"uv": "COLOR", "u2": "VALUE"}, exact=exact, resolution=(size, size), samples=samples)
            seconds, result = timed(lambda: render.render(**options), repeat=3)
            uv, u2 = result.aovs["uv"], result.aovs["u2"]
            # the 2 px image border is left out: there a 1.5 px filter reaches past the plane
            yield row("blender", variant, {"resolution": size, "samples": samples, "border_px": 2},
                      {ERROR_METRIC: max(uv_error(uv, 2), u2_error(u2, 2)), "uv_linear_error_max": uv_error(uv, 2),
                       "nan_pixels": int(np.isnan(uv).any(-1).sum())},
                      seconds)


def readme_tables(report):
    """{name: markdown table} of the README (block ``bench:render-NAME``), from a report of this bench."""
    rows = sorted(report["rows"], key=lambda r: (r["variant"] != "exact", r["params"]["resolution"]))
    label = {"exact": "exact", "default-filter": "default filter (1.5 px)"}
    lines = [[label.get(r["variant"], r["variant"]), f'{r["params"]["resolution"]}²', str(r["params"]["samples"]),
              figure(r["metrics"]["uv_error_max"], 2), figure(r["metrics"]["uv_linear_error_max"], 2),
              figure(r["seconds"])] for r in rows]
    return {"filters": markdown_table(["variant", "resolution", "samples", "max error (UV, u²)",
                                       "max error (UV alone)", "seconds"], lines)}
