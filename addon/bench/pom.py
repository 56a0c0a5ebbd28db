# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of heightmap tracing: error against true displacement, at real view angles.

Scene: one square, unstretched plane of ``PLANE`` scene units (UVs 0..1) carrying a relief of
depth ``DEPTH`` UV units, seen by an orthographic or a perspective camera that really stands
at 0°, 45°, 70°, 80° or 85° from the plane's normal (azimuth 270°: the camera stands on the
-Y side, image right = +X). The camera is framed on the relief's bounding box and the image
keeps about ``PIXELS`` square pixels, so at grazing views the image gets wide and low.

Reliefs (``RELIEFS``): ``demo`` (``core.pom.demo_height``, procedural), ``fbm256`` and
``fbm1024`` (an fBm field with texel-scale detail baked at 256² and 1024², seeded),
``walls`` (one- and two-texel walls and one-texel spikes, 256²) and ``brick`` (the procedural
brick baked at 256², hard edges). Images are float EXRs read with linear filtering, clamped
to the tile (EXTEND), in every backend.

Ground truth: the same relief as real geometry, a dense plane displaced in numpy
(:mod:`bumpkit.addon.render.displacement`) with ``truth_cuts`` quads per side (vertices on the
texel centres), rendered by Cycles and emitting its UV. The truth's own error is a row
(``backend="truth"``, variant ``resolution``): the same mesh with half the cuts against it.

Tracers: numpy on the pixel-centre rays, the node group in Cycles, the OSL script; depth in
UV units (``depth_units="UV"``) or, for 32 steps + secant, in scene units as well.
Metrics over pixels covered in both images, errors in texels of the relief's image
(|ΔUV| × texels): ``uv_error_texels_median`` / ``_p95`` / ``_p99`` / ``_max``,
``share_over_1_texel`` (fraction 0..1), ``edge_pixels`` and ``edge_error_texels_median`` /
``_p95`` / ``_p99`` (pixels whose true UV lies within ``EDGE_TEXELS`` texels of a height
discontinuity, a jump of at least ``JUMP`` between neighbour texels), ``silhouette_mismatch_pct``
(pixels covered in one image only, % of the union), ``nan_pixels``. A tracer row lists in
``at_truth_resolution`` the error metrics it does not measure above the truth's own error of
the same scene: those figures say only "at truth resolution".

The node group's node count and EEVEE compile time (``eevee_compile_ratio``: over a plain
Principled material, same run) are rows too.
"""

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import pom as core
from . import markdown_table, row, timed

ERROR_METRIC = "uv_error_texels_p99"
RESOLUTION = (128, 128)  # the pixel budget of every image (W × H ≈ 128², aspect from the view)
PIXELS = RESOLUTION[0] * RESOLUTION[1]
DEPTH = 0.05            # UV units (the plane spans one UV unit)
PLANE = 2.0             # scene units
PERSPECTIVE_DISTANCE = 4.0  # scene units from the plane's centre
REFINEMENTS = {"none": 0, "pom": 0, "binary": 6, "secant": 3}
JUMP = 0.25             # height step between neighbour texels that counts as a discontinuity
EDGE_TEXELS = 2         # edge pixels: true UV within this many texels of a discontinuity
TEXELS = 256            # texels of the demo relief's equivalent image


# geometry of the pixel-centre rays ---------------------------------------------------------------
def ortho_rays(camera, width, height):
    """(origins (H, W, 3), direction (3,), back (3,)) of an orthographic camera, row 0 on top.

    ``back`` is the unit vector towards the camera (the tracers' view vector).
    """
    m = np.array(camera.matrix_world, np.float64)
    right, up, back = (m[:3, i] / np.linalg.norm(m[:3, i]) for i in range(3))
    scale = camera.data.ortho_scale
    sx, sy = (scale, scale * height / width) if width >= height else (scale * width / height, scale)
    c = ((np.arange(width) + 0.5) / width - 0.5) * sx
    r = (0.5 - (np.arange(height) + 0.5) / height) * sy
    origins = m[:3, 3] + c[None, :, None] * right + r[:, None, None] * up
    return origins, -back, back


def plane_hits(origins, direction, obj, size, *, mirror_u=False, edge=1e-3):
    """Where the rays hit the plane ``obj`` (a ``uv_grid`` of ``size`` = (w, h)), per pixel.

    Returns (uv (H, W, 2) float64, covered (H, W) bool, clear (H, W) bool): ``clear`` leaves
    out pixels within ``edge`` (object units) of the plane's border.
    """
    m = np.array(obj.matrix_world, np.float64)
    inverse = np.linalg.inv(m)
    o = origins @ inverse[:3, :3].T + inverse[:3, 3]
    d = np.asarray(direction, np.float64) @ inverse[:3, :3].T  # one direction (3,) or one per pixel
    t = -o[..., 2] / d[..., 2]
    point = o + t[..., None] * d
    w, h = size
    margin = np.maximum(np.abs(point[..., 0]) - w / 2, np.abs(point[..., 1]) - h / 2)
    covered = margin <= 0
    clear = np.abs(margin) > edge
    uv = np.stack([point[..., 0] / w + 0.5, point[..., 1] / h + 0.5], -1)
    if mirror_u:
        uv[..., 0] = 1.0 - uv[..., 0]
    return uv, covered, clear


def tangent_frame(obj, *, mirror_u=False):
    """World-space unit T, B, N of a ``uv_grid`` plane and its world lengths per object unit along them."""
    m = np.array(obj.matrix_world, np.float64)[:3, :3]
    t = m @ np.array([-1.0 if mirror_u else 1.0, 0.0, 0.0])
    b = m @ np.array([0.0, 1.0, 0.0])
    n = np.linalg.inv(m).T @ np.array([0.0, 0.0, 1.0])
    lengths = (np.linalg.norm(t), np.linalg.norm(b))
    n = n / np.linalg.norm(n)
    t = t - n * (t @ n)
    t /= np.linalg.norm(t)
    b = np.cross(n, t) * np.sign(np.cross(n, t) @ b)
    return t, b, n, lengths


def to_tangent(vector, frame):
    t, b, n = frame[:3]
    vector = np.asarray(vector, np.float64)
    return np.stack([vector @ t, vector @ b, vector @ n], -1)


# reliefs ------------------------------------------------------------------------------------------
def fbm_image(size, seed, persistence=0.65, coarsest=4):
    """A tileable fBm height image (size, size) in 0..1: value-noise octaves from ``coarsest``
    cells per side up to one cell per texel (texel-scale detail), amplitude × ``persistence``
    per octave; ``numpy.random.Generator`` seeded with ``seed``."""
    rng = np.random.Generator(np.random.PCG64(seed))
    field = np.zeros((size, size), np.float64)
    amplitude, cells = 1.0, coarsest
    while cells <= size:
        grid = rng.random((cells, cells))
        x = (np.arange(size) + 0.5) * cells / size - 0.5  # periodic bilinear upsampling
        i0 = np.floor(x).astype(np.int64)
        t = x - i0
        i0, i1 = np.mod(i0, cells), np.mod(i0 + 1, cells)
        rows = grid[i0] * (1 - t)[:, None] + grid[i1] * t[:, None]
        field += amplitude * (rows[:, i0] * (1 - t)[None, :] + rows[:, i1] * t[None, :])
        amplitude *= persistence
        cells *= 2
    field -= field.min()
    return (field / field.max()).astype(np.float32)


def walls_image(size=256):
    """Thin walls (one and two texels wide) and one-texel spikes of height 1 on a floor at 0.2."""
    image = np.full((size, size), 0.2, np.float32)
    step = size // 8
    for k in range(8):
        column = k * step + step // 2
        image[step // 4: size - step // 4, column] = 1.0  # one texel wide, along V
    for r in (size // 4, 3 * size // 4):
        image[r: r + 2, step // 4: size - step // 4] = 1.0  # two texels wide, along U
    spikes = np.arange(step // 4, size, step)
    image[np.ix_(spikes + step // 8, spikes)] = 1.0  # single texels
    return image


def brick_image(size=256):
    from ..core.brick import brick_height, pixel_centre_uv
    from .brick import brick_values

    u, v = pixel_centre_uv(size, size)
    return np.asarray(brick_height(u, v, **brick_values(0.0)), np.float32)


def demo_image(size=TEXELS):
    """The demo relief at texel centres (row 0 on top), to find its discontinuities."""
    from ..core.brick import pixel_centre_uv

    u, v = pixel_centre_uv(size, size)
    return core.demo_height(np.stack([u.ravel(), v.ravel()], -1)).reshape(size, size)


@dataclass
class Relief:
    """A relief of the bench: ``image`` (H, W) row 0 on top (None: the procedural demo)."""

    name: str
    image: np.ndarray = None
    path: str = None  # the EXR of ``image`` (written once per process)
    _cones: dict = None
    cone_seconds: float = None

    @property
    def texels(self):
        return TEXELS if self.image is None else self.image.shape[1]

    @property
    def truth_cuts(self):
        """Quads per side of the dense truth: 4 per texel up to 256², 2 per texel above."""
        return min(4 * self.texels, 2048)

    def height(self):
        """numpy ``sample_height``, as the shaders read it (linear, clamped to the tile)."""
        return core.demo_height if self.image is None else core.bilinear_sampler(self.image, wrap=False)

    def cones(self, kind="conservative"):
        """(H, W) cone ratios of ``kind`` of ``image`` (``core.cone``, not tiling: the rays are
        clamped to the tile), baked once per process; the last bake's seconds in ``cone_seconds``."""
        self._cones = {} if self._cones is None else self._cones
        if self.image is not None and kind not in self._cones:
            from ..core.cone import cone_ratios

            start = time.perf_counter()
            self._cones[kind] = cone_ratios(self.image, wrap=False, kind=kind)
            self.cone_seconds = time.perf_counter() - start
        return self._cones.get(kind)

    def cone(self):
        """numpy ``sample_cone`` of the relief's cone ratios (read like its heights)."""
        return core.bilinear_sampler(self.cones(), wrap=False)

    def blender_cone_map(self, kind="conservative"):
        """The relief's cone map as a loaded EXR image: height in red, cone ratios of ``kind`` in green."""
        import bpy

        from ..exr import write_exr

        suffix = "cones" if kind == "conservative" else f"{kind}-cones"
        path = str(Path(self.blender_height().filepath).with_name(f"{self.name}-{suffix}.exr"))
        if not Path(path).exists():
            write_exr(path, {"R": self.image, "G": self.cones(kind), "B": np.zeros_like(self.image)})
        image = bpy.data.images.load(path, check_existing=True)
        image.colorspace_settings.name = "Non-Color"
        return image

    def edges(self):
        """(texels, texels) bool, row 0 on top: within ``EDGE_TEXELS`` of a height discontinuity."""
        image = demo_image() if self.image is None else self.image
        jump = np.zeros(image.shape, bool)
        du = np.abs(np.diff(image, axis=1)) >= JUMP
        dv = np.abs(np.diff(image, axis=0)) >= JUMP
        jump[:, :-1] |= du
        jump[:, 1:] |= du
        jump[:-1] |= dv
        jump[1:] |= dv
        near = jump.copy()
        padded = np.pad(jump, EDGE_TEXELS)
        rows, cols = jump.shape
        for dy in range(-EDGE_TEXELS, EDGE_TEXELS + 1):
            for dx in range(-EDGE_TEXELS, EDGE_TEXELS + 1):
                near |= padded[EDGE_TEXELS + dy: EDGE_TEXELS + dy + rows, EDGE_TEXELS + dx: EDGE_TEXELS + dx + cols]
        return near

    def blender_cone_ratios(self, kind="conservative"):
        """The relief's cone ratios of ``kind`` as a loaded one-channel EXR image (``pom.build``'s
        ``cone_skip``)."""
        import bpy

        from ..exr import write_exr

        path = str(Path(self.blender_height().filepath).with_name(f"{self.name}-{kind}-ratios.exr"))
        if not Path(path).exists():
            write_exr(path, {"Y": self.cones(kind)})
        image = bpy.data.images.load(path, check_existing=True)
        image.colorspace_settings.name = "Non-Color"
        return image

    def blender_height(self):
        """The relief as the shaders read it: a height node group, or a loaded Blender image."""
        from ...node_groups import pom as builder

        if self.image is None:
            return builder.demo_height_group()
        import bpy

        if self.path is None:
            from ..exr import write_exr

            global _IMAGE_DIR
            if _IMAGE_DIR is None:
                _IMAGE_DIR = tempfile.TemporaryDirectory(prefix="bumpkit-pom-bench-")
            self.path = str(Path(_IMAGE_DIR.name) / f"{self.name}.exr")
            write_exr(self.path, {"Y": self.image})
        image = bpy.data.images.load(self.path, check_existing=True)
        image.colorspace_settings.name = "Non-Color"
        return image


_IMAGE_DIR = None
_RELIEFS = {}


def relief_named(name):
    """The relief ``name`` of ``RELIEF_NAMES`` (images made once per process)."""
    makers = {"demo": lambda: None, "fbm256": lambda: fbm_image(256, seed=1),
              "fbm1024": lambda: fbm_image(1024, seed=2), "walls": walls_image, "brick": brick_image}
    if name not in makers:
        raise ValueError(f"relief={name!r}: allowed are {', '.join(makers)}")
    if name not in _RELIEFS:
        _RELIEFS[name] = Relief(name, makers[name]())
    return _RELIEFS[name]


# cameras and rays ---------------------------------------------------------------------------------
CAMERAS = ("ortho", "perspective")


def framed_camera(kind, view, pixels=PIXELS, depth=DEPTH):
    """A camera at ``view`` degrees framed on the relief's bounding box; returns (camera, (W, H)).

    The image keeps about ``pixels`` square pixels; its aspect follows the box's projection.
    """
    import bpy

    from .. import render

    if kind == "ortho":
        camera = render.camera_ortho(scale=PLANE, view_deg=view, azimuth_deg=270.0, distance=10.0)
    elif kind == "perspective":
        camera = render.camera_perspective(view, azimuth_deg=270.0, distance=PERSPECTIVE_DISTANCE)
    else:
        raise ValueError(f"camera={kind!r}: allowed are {', '.join(CAMERAS)}")
    bpy.context.view_layer.update()
    half = PLANE / 2
    corners = np.array([(x, y, z) for x in (-half, half) for y in (-half, half) for z in (0.0, -depth * PLANE)])
    inverse = np.linalg.inv(np.array(camera.matrix_world, np.float64))
    local = corners @ inverse[:3, :3].T + inverse[:3, 3]
    if kind == "ortho":
        x, y = local[:, 0], local[:, 1]
    else:
        x, y = local[:, 0] / -local[:, 2], local[:, 1] / -local[:, 2]
    centre_y = (y.max() + y.min()) / 2  # the image is shifted up or down onto the box
    extent_x = 1.02 * np.abs(x).max()  # a margin of empty pixels around the relief
    extent_y = 1.02 * (y.max() - y.min()) / 2
    width = max(8, int(round(math.sqrt(pixels * extent_x / extent_y))))
    height = max(8, int(math.ceil(width * extent_y / extent_x)))
    span = 2 * max(extent_x, extent_y * width / height)  # of the wider image side
    if kind == "ortho":
        camera.data.ortho_scale = span
    else:
        camera.data.angle = 2 * math.atan(extent_x)
    camera.data.shift_y = centre_y / span
    bpy.context.view_layer.update()
    return camera, (width, height)


def camera_rays(camera, width, height):
    """(origins (H, W, 3), directions (H, W, 3) unit) of the pixel-centre rays, row 0 on top.

    Orthographic (the scale spans the wider side) or perspective (sensor fit horizontal, as
    ``render.camera_perspective`` sets it), with the camera's ``shift_x/y``.
    """
    m = np.array(camera.matrix_world, np.float64)
    right, up, back = (m[:3, i] / np.linalg.norm(m[:3, i]) for i in range(3))
    data = camera.data
    span = data.ortho_scale if data.type == "ORTHO" else 2 * math.tan(data.angle / 2)
    sx, sy = (span, span * height / width)
    if data.type == "ORTHO" and height > width:
        sx, sy = span * width / height, span
    c = ((np.arange(width) + 0.5) / width - 0.5) * sx + data.shift_x * span
    r = (0.5 - (np.arange(height) + 0.5) / height) * sy + data.shift_y * span
    offsets = c[None, :, None] * right + r[:, None, None] * up
    if data.type == "ORTHO":
        return m[:3, 3] + offsets, np.broadcast_to(-back, offsets.shape)
    directions = offsets - back
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    return np.broadcast_to(m[:3, 3], directions.shape), directions


def cast_bilinear(image, origins, directions, *, depth, plane=PLANE, wrap=False, extent=None):
    """Exact hits of straight rays on the relief of ``image`` read bilinearly (clamped, EXTEND;
    ``wrap``: repeated, REPEAT, over a square of ``extent`` scene units, default ``plane``).

    ``image`` (H, W) heights, row 0 on top; ``origins`` / ``directions`` (..., 3) world rays
    (the plane of ``plane`` scene units at the origin, facing +Z, relief ``depth`` UV units
    below it). Marches the texel-centre cells the ray crosses (a 2-D DDA) and solves, in each,
    the quadratic that the bilinear patch gives along the ray, in float64. Returns
    (uv (..., 2), hit (...) bool). Like the displaced plane it stands for, the relief is an open
    surface: a ray entering the box through a side below the surface meets its underside.
    """
    img = np.asarray(image, np.float64)
    rows, cols = img.shape
    shape = origins.shape[:-1]
    o = np.asarray(origins, np.float64).reshape(-1, 3)
    d = np.broadcast_to(np.asarray(directions, np.float64), origins.shape).reshape(-1, 3)
    scale = np.array([cols / plane, -rows / plane, 1.0 / (depth * plane)])
    # texel-centre coordinates: x = u·W - 0.5, y = (1 - v)·H - 0.5, height h = 1 + z / depth
    start = o * scale + np.array([cols / 2 - 0.5, rows / 2 - 0.5, 1.0])
    step = d * scale
    reach = (plane if extent is None else extent) / plane / 2  # repeats either side of the centre
    low = np.array([cols / 2 - 0.5 - reach * cols, rows / 2 - 0.5 - reach * rows, 0.0])
    high = np.array([cols / 2 - 0.5 + reach * cols, rows / 2 - 0.5 + reach * rows, 1.0])
    first, last = np.floor(low[:2]).astype(np.int64), np.floor(high[:2]).astype(np.int64)  # cells: -1, W - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (low - start) / step, (high - start) / step
    t0 = np.where(step == 0, np.where((start >= low) & (start <= high), -np.inf, np.inf), t0)
    t1 = np.where(step == 0, np.where((start >= low) & (start <= high), np.inf, -np.inf), t1)
    t_in = np.minimum(t0, t1).max(-1)
    t_out = np.maximum(t0, t1).min(-1)
    count = len(o)
    hit_t = np.full(count, np.nan)
    active = np.flatnonzero(t_in < t_out)
    t = t_in[active]
    point = start[active] + t[:, None] * step[active]
    cell = np.clip(np.floor(point[:, :2]), first, last).astype(np.int64)
    # a ray entering exactly on a boundary while moving backwards belongs to the lower cell
    for axis in (0, 1):
        back = (step[active, axis] < 0) & (point[:, axis] == cell[:, axis])
        cell[back, axis] -= 1
    cell = np.clip(cell, first, last)
    while active.size:
        s = step[active]
        sx, sy, sz = s[:, 0], s[:, 1], s[:, 2]
        p0 = start[active] + t[:, None] * s  # segment start
        with np.errstate(divide="ignore", invalid="ignore"):
            next_x = np.where(sx > 0, (cell[:, 0] + 1 - p0[:, 0]) / sx, np.where(sx < 0, (cell[:, 0] - p0[:, 0]) / sx, np.inf))
            next_y = np.where(sy > 0, (cell[:, 1] + 1 - p0[:, 1]) / sy, np.where(sy < 0, (cell[:, 1] - p0[:, 1]) / sy, np.inf))
        length = np.minimum(np.minimum(next_x, next_y), t_out[active] - t)
        length = np.maximum(length, 0.0)
        ix, iy = cell[:, 0], cell[:, 1]
        if wrap:
            cx0, cx1, cy0, cy1 = np.mod(ix, cols), np.mod(ix + 1, cols), np.mod(iy, rows), np.mod(iy + 1, rows)
        else:
            cx0, cx1 = np.clip(ix, 0, cols - 1), np.clip(ix + 1, 0, cols - 1)
            cy0, cy1 = np.clip(iy, 0, rows - 1), np.clip(iy + 1, 0, rows - 1)
        h00, h10, h01, h11 = img[cy0, cx0], img[cy0, cx1], img[cy1, cx0], img[cy1, cx1]
        a0, b0 = p0[:, 0] - ix, p0[:, 1] - iy  # local coordinates at τ = 0, moving by (sx, sy) per τ
        # f(τ) = h(τ) - H(a(τ), b(τ)) = A τ² + B τ + C
        k1, k2, k3 = h10 - h00, h01 - h00, h00 - h10 - h01 + h11
        C = p0[:, 2] - (h00 + k1 * a0 + k2 * b0 + k3 * a0 * b0)
        B = sz - (k1 * sx + k2 * sy + k3 * (a0 * sy + b0 * sx))
        A = -k3 * sx * sy
        root = _first_root(A, B, C, length)
        found = np.isfinite(root)
        hit_t[active[found]] = t[found] + root[found]
        t_end = t + length
        leaving = (~found) & (t_end < t_out[active] - 1e-12)
        move_x = next_x <= next_y
        cell[:, 0] += np.where(move_x, np.sign(sx), 0).astype(np.int64)
        cell[:, 1] += np.where(~move_x, np.sign(sy), 0).astype(np.int64)
        keep = leaving & (cell[:, 0] >= first[0]) & (cell[:, 0] <= last[0]) & (cell[:, 1] >= first[1]) & \
            (cell[:, 1] <= last[1])
        active, t, cell = active[keep], t_end[keep], cell[keep]
    hit = np.isfinite(hit_t)
    point = start + np.nan_to_num(hit_t)[:, None] * step
    uv = np.stack([(point[:, 0] + 0.5) / cols, 1.0 - (point[:, 1] + 0.5) / rows], -1)
    return uv.reshape(*shape, 2), hit.reshape(shape)


def _first_root(A, B, C, length):
    """Smallest τ in [0, length] with A τ² + B τ + C = 0, NaN where none."""
    root = np.full(A.shape, np.nan)
    root[C == 0] = 0.0
    linear = np.abs(A) * np.maximum(length, 1e-300) < 1e-12 * np.maximum(np.abs(B), 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = -C / B
        disc = B * B - 4 * A * C
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (B + np.copysign(sq, B))  # the stable quadratic form
        r1, r2 = q / A, C / q
    candidates = np.where(linear[:, None], np.stack([lin, np.full_like(lin, np.nan)], -1),
                          np.where((disc >= 0)[:, None], np.stack([r1, r2], -1), np.nan))
    inside = (candidates >= 0) & (candidates <= length[:, None])
    best = np.where(inside, candidates, np.inf).min(-1)
    open_ = np.isnan(root) & np.isfinite(best)
    root[open_] = best[open_]
    return root


# materials ----------------------------------------------------------------------------------------
def _traced_shader(tree, emission, uv, alpha):
    """The shader emitting the traced UV where ``alpha`` is 1 and nothing (transparent) where it is 0."""
    tree.links.new(uv, emission.inputs["Color"])
    mix = tree.nodes.new("ShaderNodeMixShader")
    transparent = tree.nodes.new("ShaderNodeBsdfTransparent")
    tree.links.new(alpha, mix.inputs["Fac"])
    tree.links.new(transparent.outputs[0], mix.inputs[1])
    tree.links.new(emission.outputs[0], mix.inputs[2])
    return mix.outputs[0]


def _traced_material(tree, emission, uv, alpha):
    """Emit the traced UV where ``alpha`` is 1 and nothing (transparent) where it is 0."""
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(_traced_shader(tree, emission, uv, alpha), output.inputs["Surface"])


def _early_out_material(tree, emission, node, stops):
    """:func:`_traced_material` through the tracer's early-out branches (``pom.early_out_shader``)."""
    from ...node_groups import pom as builder
    from ...node_groups.graph import Graph, S

    g = Graph(tree)

    def shade(k):
        branch = tree.nodes.new("ShaderNodeEmission")
        branch.inputs["Strength"].default_value = 1.0
        return S(g, _traced_shader(tree, branch, node.outputs[f"UV {k}"], node.outputs[f"Alpha {k}"]))

    last = S(g, _traced_shader(tree, emission, node.outputs["UV"], node.outputs["Alpha"]))
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(builder.early_out_shader(g, node, stops, shade, last).socket, output.inputs["Surface"])


def _depth_values(depth, depth_units):
    """(depth, tile) of the tracer: UV units, or scene units with one UV unit = ``PLANE``."""
    return (depth, (1.0, 1.0)) if depth_units == "UV" else (depth * PLANE, (PLANE, PLANE))


def node_material(plane, height, steps, refinement, depth=DEPTH, depth_units="UV", search="linear", min_steps=None,
                  stops=(), cone_skip=None, cone_skip_steps=1):
    """The node group tracer on ``plane``, emitting its UV; returns the group (``search`` "cone":
    ``height`` is a cone map image; ``min_steps`` default: a quarter of ``steps``; ``stops``:
    early-out branches after these stages, ``pom.early_out_shader``; ``cone_skip``: an image of
    the cone ratios of ``height``, with ``cone_skip_steps``, ``pom.build``)."""
    from .. import render
    from ...node_groups import pom as builder

    label = f"{search} {refinement} {steps} {depth_units}" + "".join(f" {k}" for k in stops) + (" skip" if cone_skip else "") + \
        (f" {cone_skip_steps}" if cone_skip and cone_skip_steps != 1 else "")
    group = builder.ensure_pom_group(height, name=f"POM bench {height.name} {label}",
                                     max_steps=steps, refinement=refinement, refine_steps=REFINEMENTS[refinement],
                                     depth_units=depth_units, clamp_uv=True, interpolation="Linear", search=search,
                                     stops=stops, cone_skip=cone_skip, cone_skip_steps=cone_skip_steps)
    material, tree, emission = render.emission_material(f"nodes {label}", obj=plane)
    node = builder.pom_node(tree, group)
    value, tile = _depth_values(depth, depth_units)
    values = {"Depth": value, "Min Steps": min_steps or max(1, steps // 4)}
    if depth_units == "SCENE":
        values.update({"Tile Size U": tile[0], "Tile Size V": tile[1]})
    for key, value in values.items():
        node.inputs[key].default_value = value
    if stops:
        _early_out_material(tree, emission, node, stops)
    else:
        _traced_material(tree, emission, node.outputs["UV"], node.outputs["Alpha"])
    return group


def osl_material(plane, height, steps, refinement, depth=DEPTH, depth_units="UV", search="linear"):
    """The OSL tracer on ``plane`` (the demo compiled in, or an image), emitting its UV."""
    from .. import render
    from ...node_groups import pom as builder

    material, tree, emission = render.emission_material(f"osl {refinement} {steps} {depth_units}", obj=plane)
    if getattr(height, "bl_idname", None) == "ShaderNodeTree":
        script = builder.osl_script_node(tree, "demo")
    else:
        script = builder.osl_script_node(tree, image=height)
        script.inputs["Interpolation"].default_value = "linear"
    uv = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uv.outputs["UV"], script.inputs["UV"])
    value, _ = _depth_values(depth, depth_units)
    values = {"Depth": value, "SceneUnits": int(depth_units == "SCENE"), "MinSteps": max(1, steps // 4),
              "MaxSteps": steps, "Refinement": core.REFINEMENTS.index(refinement),
              "RefineSteps": REFINEMENTS[refinement], "ClampUV": 1, "NormalScheme": "none",
              "Search": core.SEARCHES.index(search)}
    for key, value in values.items():
        script.inputs[key].default_value = value
    _traced_material(tree, emission, script.outputs["TracedUV"], script.outputs["Alpha"])


def numpy_trace(camera, plane, resolution, steps, refinement, *, height=core.demo_height, depth=DEPTH,
                depth_units="UV", cone=None):
    """The numpy tracer on the pixel-centre rays: (uv (H, W, 2), alpha (H, W)); ``depth`` in UV units;
    ``cone``: a ``sample_cone`` (cone search) or None (linear)."""
    origins, directions = camera_rays(camera, *resolution)
    uv, covered, _ = plane_hits(origins, directions, plane, (PLANE, PLANE))
    frame = tangent_frame(plane)
    value, tile = _depth_values(depth, depth_units)
    e = to_tangent(-directions[covered], frame)
    result = core.trace(height, uv[covered].astype(np.float32), e.astype(np.float32), depth=value, tile=tile,
                        min_steps=max(1, steps // 4), max_steps=steps, refinement=refinement,
                        refine_steps=REFINEMENTS[refinement], clamp_uv=True,
                        search="linear" if cone is None else "cone", sample_cone=cone)
    out_uv = np.zeros(uv.shape, np.float32)
    out_alpha = np.zeros(uv.shape[:2], np.float32)
    out_uv[covered], out_alpha[covered] = result.uv, result.alpha
    return out_uv, out_alpha


# metrics ------------------------------------------------------------------------------------------
ERROR_KEYS = ("uv_error_texels_median", "uv_error_texels_p95", "uv_error_texels_p99", "uv_error_texels_max",
              "edge_error_texels_median", "edge_error_texels_p95", "edge_error_texels_p99")


def _spread(prefix, error):
    if not error.size:
        return {}
    return {f"{prefix}_median": float(np.median(error)), f"{prefix}_p95": float(np.percentile(error, 95)),
            f"{prefix}_p99": float(np.percentile(error, 99))}


def metrics(uv, alpha, truth_uv, truth_alpha, *, texels=TEXELS, edges=None):
    """The bench's metrics of a traced image against the ground truth (both (H, W, 2), (H, W)).

    ``edges`` (texels, texels) bool, row 0 on top, marks the texels near a discontinuity.
    """
    covered, truth = alpha > 0.5, truth_alpha > 0.5
    both = covered & truth
    nan = int((~np.isfinite(uv)).any(-1)[covered].sum())
    error = np.linalg.norm(np.nan_to_num(uv - truth_uv), axis=-1)[both] * texels
    union = int((covered | truth).sum())
    result = {**_spread("uv_error_texels", error),
              "uv_error_texels_max": float(error.max()) if error.size else 0.0,
              "share_over_1_texel": float((error > 1.0).mean()) if error.size else 0.0,
              "silhouette_mismatch_pct": 100.0 * int((covered ^ truth).sum()) / max(union, 1),
              "nan_pixels": nan}
    if edges is not None:
        rows, cols = edges.shape
        true_uv = np.nan_to_num(truth_uv[both])
        column = np.clip(np.floor(true_uv[:, 0] * cols), 0, cols - 1).astype(np.int64)
        line = np.clip(np.floor((1.0 - true_uv[:, 1]) * rows), 0, rows - 1).astype(np.int64)
        near = edges[line, column]
        result["edge_pixels"] = int(near.sum())
        result.update(_spread("edge_error_texels", error[near]))
    return result


def at_truth_resolution(tracer, truth):
    """The error metrics of ``tracer`` that do not lie above the truth's own error ``truth``."""
    return [key for key in ERROR_KEYS if key in tracer and key in truth and tracer[key] <= truth[key]]


def tracer_row(backend, variant, params, measured, seconds, truth_error):
    result = row(backend, variant, params, measured, seconds)
    result["at_truth_resolution"] = at_truth_resolution(measured, truth_error)
    return result


class PeakMemory:
    """Cycles' own memory during the renders, the largest value of its render statistics (MB).

    The statistics read "Mem: 12.3M | ..." (and "Peak: ..." where the engine reports one).
    """

    def __init__(self):
        import re

        self.pattern = re.compile(r"(?:Peak|Mem):?\s*([0-9.]+)\s*([KMG])")
        self.peak = None

    def __call__(self, *args):
        text = " ".join(str(a) for a in args)
        for number, unit in self.pattern.findall(text):
            value = float(number) * {"K": 1 / 1024, "M": 1.0, "G": 1024.0}[unit]
            self.peak = max(self.peak or 0.0, value)

    def __enter__(self):
        import bpy

        bpy.app.handlers.render_stats.append(self)
        return self

    def __exit__(self, *exc):
        import bpy

        bpy.app.handlers.render_stats.remove(self)


def truth_render(relief, camera_kind, view, *, cuts, pixels=PIXELS, repeat=1, depth=DEPTH):
    """Render the displaced plane; returns (uv, alpha, seconds, peak MB, resolution)."""
    from .. import render
    from ..render.displacement import displaced_plane

    render.reset()
    displaced_plane(relief.height(), size=PLANE, depth=depth * PLANE, cuts=cuts)
    _, resolution = framed_camera(camera_kind, view, pixels, depth)
    with PeakMemory() as memory:
        seconds, result = timed(lambda: render.render(resolution=resolution), repeat=repeat, warmup=0)
    return result.rgb[..., :2].copy(), result.alpha.copy(), seconds, memory.peak, resolution


def eevee_compile_rows(steps_list):
    """Node count and EEVEE shader compile time of the group against a plain Principled material.

    An EEVEE final render here compiles its materials each time, so compile time = the shortest
    of two renders of a plane with the material minus that of the same scene without a plane
    (software OpenGL: only the ratio to the Principled material of the same run means much).
    """
    from .. import compat, render
    from ...node_groups import pom as builder
    from ...node_groups.graph import count_nodes

    def measure(build):
        render.reset()
        render.camera_ortho(scale=PLANE)
        info = build(render.uv_plane(size=PLANE)) if build else None
        times = []
        for _ in range(2):
            start = time.perf_counter()
            render.render(engine="eevee", resolution=(16, 16))
            times.append(time.perf_counter() - start)
        return min(times), info

    def principled(plane):
        plane.data.materials.append(compat.new_material("Principled"))

    measure(None)  # warm-up
    empty, _ = measure(None)
    baseline = max(measure(principled)[0] - empty, 1e-3)
    for steps in steps_list:
        seconds, group = measure(lambda plane: node_material(plane, builder.demo_height_group(), steps, "pom"))
        compile_seconds = max(seconds - empty, 1e-3)
        nodes = sum(count_nodes(group).values())
        yield row("nodes", "eevee-compile pom", {"steps": steps},
                  {"node_count": nodes, "eevee_compile_ratio": compile_seconds / baseline,
                   "compile_seconds": compile_seconds, "principled_compile_seconds": baseline,
                   "empty_scene_seconds": empty}, seconds)


VIEWS = (0.0, 45.0, 70.0, 80.0, 85.0)
STEEP = (45.0, 70.0, 85.0)
# (steps, refinement, depth units); min steps = steps // 4
VARIANTS = ((8, "none", "UV"), (8, "pom", "UV"), (32, "none", "UV"), (32, "pom", "UV"), (32, "binary", "UV"),
            (32, "secant", "UV"), (128, "secant", "UV"), (32, "secant", "SCENE"))
SHORT_VARIANTS = ((8, "pom", "UV"), (32, "none", "UV"), (32, "pom", "UV"), (32, "binary", "UV"), (32, "secant", "UV"))
REFERENCE_VARIANT = ((32, "secant", "UV"),)
# the cone search at several stage counts, to meet 32+secant's error at the least time
CONE_VARIANTS = tuple((steps, "secant", "UV", "cone") for steps in (8, 12, 16, 24, 32))


def scenes(quick):
    """(relief, camera, view, variants) of the bench grid; the demo (a mesh truth, which resets
    the file and so the node groups) comes last."""
    if quick:
        return [("fbm256", "ortho", 70.0, ((8, "pom", "UV"), (32, "secant", "UV"), (32, "secant", "SCENE"),
                                           (16, "secant", "UV", "cone"))),
                ("walls", "perspective", 45.0, REFERENCE_VARIANT)]
    grid = [("fbm256", "ortho", view, VARIANTS) for view in VIEWS]
    deep = SHORT_VARIANTS + ((128, "secant", "UV"),)  # the 1024² field needs more steps: how many
    grid += [("fbm1024", "ortho", view, deep) for view in STEEP]
    grid += [(name, "ortho", view, SHORT_VARIANTS) for name in ("walls", "brick") for view in STEEP]
    grid += [(name, "perspective", view, REFERENCE_VARIANT) for name in ("fbm256", "walls") for view in VIEWS]
    grid += [(name, "ortho", view, CONE_VARIANTS) for name in ("fbm256", "fbm1024", "walls", "brick") for view in STEEP]
    grid += [("demo", "ortho", view, SHORT_VARIANTS) for view in STEEP]
    return grid


MESH_CHECKS = {("fbm256", "ortho", 70.0), ("walls", "ortho", 70.0), ("fbm256", "perspective", 70.0)}


def _clear_scene():
    """Remove objects, meshes, materials and cameras; node groups and images stay for reuse."""
    import bpy

    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.cameras):
        for item in list(collection):
            collection.remove(item)


def scene_rows(name, camera_kind, view, variants, *, pixels, repeat, cuts_scale=1, mesh=None):
    """The truth, its own error and every tracer row of one scene.

    Image reliefs: the truth is :func:`cast_bilinear` (float64); its own error is the same cast
    on the rays rounded to float32 (what every tracer gets), and in ``MESH_CHECKS`` scenes a
    dense displaced mesh rendered by Cycles (``mesh``: its row, uv and alpha from
    :func:`mesh_truth`) is compared with it. The demo relief: a dense mesh, its own error the
    mesh with half the cuts.
    """
    import bpy

    from .. import render

    relief = relief_named(name)
    cuts = max(16, relief.truth_cuts // cuts_scale)
    edges = relief.edges()
    scene = {"relief": name, "camera": camera_kind, "view_deg": view, "texels": relief.texels}

    def measure(uv, alpha, truth):
        return metrics(uv, alpha, *truth, texels=relief.texels, edges=edges)

    if relief.image is None:
        mesh = mesh_truth(name, camera_kind, view, pixels=pixels, cuts_scale=cuts_scale)
        mesh_row, *truth = mesh
        resolution = mesh_row["params"]["resolution"]
        yield mesh_row
        coarse_uv, coarse_alpha, seconds, peak, _ = truth_render(relief, camera_kind, view, cuts=cuts // 2,
                                                                 pixels=pixels)
        truth_error = measure(coarse_uv, coarse_alpha, truth)
        yield row("truth", "resolution", {**scene, "resolution": list(resolution), "cuts": cuts // 2,
                                          "against": f"dense-{cuts}"}, truth_error, seconds, peak)
    _clear_scene()
    plane = render.uv_plane(size=PLANE, name="Relief")
    camera, resolution = framed_camera(camera_kind, view, pixels)
    scene["resolution"] = list(resolution)
    height = relief.blender_height()
    bpy.context.view_layer.update()
    if relief.image is not None:
        origins, directions = camera_rays(camera, *resolution)
        seconds, (uv, hit) = timed(lambda: cast_bilinear(relief.image, origins, directions, depth=DEPTH),
                                   repeat=repeat, warmup=0)
        truth = (uv, hit.astype(np.float32))
        yield row("truth", "exact", scene, {"nan_pixels": 0, "covered_pct": 100.0 * float(hit.mean())}, seconds)
        rounded = cast_bilinear(relief.image, origins.astype(np.float32), directions.astype(np.float32), depth=DEPTH)
        truth_error = measure(rounded[0], rounded[1].astype(np.float32), truth)
        yield row("truth", "resolution", {**scene, "against": "exact", "rays": "float32"}, truth_error, seconds)
        if mesh is not None:
            mesh_row, *mesh_image = mesh
            yield mesh_row
            yield row("truth", f"{mesh_row['variant']} vs exact", scene, measure(*mesh_image, truth),
                      mesh_row["seconds"], mesh_row.get("peak_mb"))
    sampler = relief.height()
    for steps, refinement, depth_units, *search in variants:
        search = search[0] if search else "linear"
        params = {**scene, "steps": steps, "min_steps": max(1, steps // 4), "refinement": refinement,
                  "refine_steps": REFINEMENTS[refinement], "depth_units": depth_units}
        variant = f"{steps}+{refinement}" + ("" if depth_units == "UV" else " scene units")
        cone = None
        if search == "cone":
            variant = f"cone {variant}"
            cone = relief.cone()
            params.update(search="cone", cone_bake_seconds=relief.cone_seconds)
        seconds, (uv, alpha) = timed(lambda: numpy_trace(camera, plane, resolution, steps, refinement,
                                                         height=sampler, depth_units=depth_units, cone=cone),
                                     repeat=repeat, warmup=0)
        yield tracer_row("numpy", variant, params, measure(uv, alpha, truth), seconds, truth_error)
        for backend, build in (("nodes", node_material), ("osl", osl_material)):
            build(plane, relief.blender_cone_map() if cone else height, steps, refinement, depth_units=depth_units,
                  search=search)
            osl = backend == "osl"
            seconds, result = timed(lambda: render.render(resolution=resolution, osl=osl), repeat=repeat, warmup=1)
            yield tracer_row(backend, variant, params, measure(result.rgb[..., :2], result.alpha, truth), seconds,
                             truth_error)


def mesh_truth(name, camera_kind, view, *, pixels, cuts_scale=1):
    """The dense displaced mesh of a scene rendered by Cycles: (row, uv, alpha); resets the file."""
    relief = relief_named(name)
    cuts = max(16, relief.truth_cuts // cuts_scale)
    uv, alpha, seconds, peak, resolution = truth_render(relief, camera_kind, view, cuts=cuts, pixels=pixels)
    params = {"relief": name, "camera": camera_kind, "view_deg": view, "texels": relief.texels,
              "resolution": list(resolution)}
    measured = {"nan_pixels": int((~np.isfinite(uv)).any(-1).sum()), "covered_pct": 100.0 * float((alpha > 0.5).mean())}
    return row("truth", f"dense-{cuts}", params, measured, seconds, peak), uv, alpha


def rows(quick):
    pixels = 48 * 48 if quick else PIXELS
    repeat = 1 if quick else 2
    cuts_scale = 4 if quick else 1
    grid = scenes(quick)
    checks = {} if quick else {key: mesh_truth(*key, pixels=pixels) for key in sorted(MESH_CHECKS)}
    from .. import render

    render.reset()  # the mesh checks come first: the tracer scenes then keep their node groups
    for name, camera_kind, view, variants in grid:
        yield from scene_rows(name, camera_kind, view, variants, pixels=pixels, repeat=repeat,
                              cuts_scale=cuts_scale, mesh=checks.get((name, camera_kind, view)))
    yield from eevee_compile_rows((8,) if quick else (8, 32, 64))


# plots and README tables (drawn from the committed report) -----------------------------------------
def _scene_rows(report, *, relief, camera="ortho", view=None):
    """Rows of one relief and camera (and view), tracer and truth alike."""
    return [r for r in report["rows"] if r["params"].get("relief") == relief and r["params"].get("camera") == camera
            and (view is None or r["params"].get("view_deg") == view)]


def _plotted(relief, view):
    def select(r):
        return (r["params"].get("relief") == relief and r["params"].get("camera") == "ortho"
                and r["params"].get("view_deg") == view and (r["backend"] != "truth" or r["variant"] == "resolution"))

    return select


PLOTS = {"": ("uv_error_texels_p99", "fBm 256², orthographic, 70° (truth = its own error)", _plotted("fbm256", 70.0)),
         "-edges": ("edge_error_texels_p99", "walls 256², orthographic, 70°, pixels near a wall",
                    _plotted("walls", 70.0))}
TRUTH_MARK = "†"  # a figure not above the truth's own error: "at truth resolution"


def _figure(value):
    if value == 0:
        return "0"
    if abs(value) >= 100:
        return f"{value:.0f}"
    return f"{value:.3g}" if abs(value) >= 1e-3 else f"{value:.1e}".replace("e-0", "e-")


def _cell(r, key):
    if r is None or key not in r["metrics"]:
        return "–"
    text = _figure(r["metrics"][key])
    return text + TRUTH_MARK if key in r.get("at_truth_resolution", ()) else text


def _find(rows, backend, variant, view=None):
    return next((r for r in rows if r["backend"] == backend and r["variant"] == variant
                 and (view is None or r["params"]["view_deg"] == view)), None)


def _variants(rows):
    return list(dict.fromkeys(r["variant"] for r in rows if r["backend"] == "nodes"))


def readme_tables(report):
    """{name: markdown table} of the README (block ``bench:pom-NAME``), from a report of this bench."""
    tables = {}
    fbm = _scene_rows(report, relief="fbm256")
    views = sorted({r["params"]["view_deg"] for r in fbm})
    header = ["steps+refinement"] + [f"{v:g}°: p95 / p99 / max" for v in views] + ["s nodes / OSL / numpy 70°"]
    lines = []
    for variant in _variants(fbm):
        cells = [variant]
        for view in views:
            r = _find(fbm, "nodes", variant, view)
            cells.append(" / ".join(_cell(r, k) for k in ("uv_error_texels_p95", "uv_error_texels_p99",
                                                          "uv_error_texels_max")))
        cells.append(" / ".join(_figure(r["seconds"]) if r else "–" for r in
                                (_find(fbm, b, variant, 70.0) for b in ("nodes", "osl", "numpy"))))
        lines.append(cells)
    for label, variant in (("truth's own error", "resolution"),):
        lines.append([label] + [" / ".join(_cell(_find(fbm, "truth", variant, v), k) for k in
                                           ("uv_error_texels_p95", "uv_error_texels_p99", "uv_error_texels_max"))
                                for v in views] + ["–"])
    tables["views"] = markdown_table(header, lines)

    header = ["relief", "steps+refinement"] + [f"{v:g}°: p95 / p99 / edge p99 / > 1 texel" for v in STEEP]
    header.append("silhouette % 70°")
    lines = []
    for relief in ("fbm256", "fbm1024", "walls", "brick", "demo"):
        rows = _scene_rows(report, relief=relief)
        if not rows:
            continue
        for variant in [v for v in _variants(rows) if "scene" not in v] + ["resolution"]:
            backend = "truth" if variant == "resolution" else "nodes"
            cells = [relief, "truth's own error" if variant == "resolution" else variant]
            for view in STEEP:
                r = _find(rows, backend, variant, view)
                share = "–" if r is None else f"{100 * r['metrics']['share_over_1_texel']:.2g} %"
                cells.append(" / ".join(_cell(r, k) for k in ("uv_error_texels_p95", "uv_error_texels_p99",
                                                              "edge_error_texels_p99")) + f" / {share}")
            r = _find(rows, backend, variant, 70.0)
            cells.append("–" if r is None else _figure(r["metrics"]["silhouette_mismatch_pct"]))
            lines.append(cells)
    tables["reliefs"] = markdown_table(header, lines)

    header = ["relief", "camera"] + [f"{v:g}°: p95 / p99 / edge p99" for v in views]
    lines = []
    for relief, camera in (("fbm256", "ortho"), ("fbm256", "perspective"), ("walls", "perspective")):
        rows = _scene_rows(report, relief=relief, camera=camera)
        cells = [relief, camera]
        for view in views:
            r = _find(rows, "nodes", "32+secant", view)
            cells.append(" / ".join(_cell(r, k) for k in ("uv_error_texels_p95", "uv_error_texels_p99",
                                                          "edge_error_texels_p99")))
        lines.append(cells)
    tables["cameras"] = markdown_table(header, lines)

    lines = []
    for r in report["rows"]:
        if r["backend"] == "truth" and r["variant"] != "exact" and r["variant"] != "resolution" \
                and "vs exact" in r["variant"]:
            p = r["params"]
            lines.append([p["relief"], p["camera"], f"{p['view_deg']:g}°", r["variant"]] +
                         [_cell(r, k) for k in ("uv_error_texels_p95", "uv_error_texels_p99", "edge_error_texels_p99")]
                         + [_figure(r["metrics"]["silhouette_mismatch_pct"]), _figure(r["seconds"])])
    eevee = [r for r in report["rows"] if r["variant"] == "eevee-compile pom"]
    tables["eevee"] = markdown_table(
        ["steps", "nodes", "EEVEE compile s", "over a Principled material"],
        [[str(r["params"]["steps"]), str(int(r["metrics"]["node_count"])), _figure(r["metrics"]["compile_seconds"]),
          _figure(r["metrics"]["eevee_compile_ratio"])] for r in eevee])
    tables["mesh"] = markdown_table(["relief", "camera", "view", "compared", "p95", "p99", "edge p99", "silhouette %",
                                 "mesh s"], lines)
    return tables
