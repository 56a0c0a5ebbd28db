# SPDX-License-Identifier: GPL-3.0-or-later
"""Every sidebar generator, applied with its defaults to the cube of a new file, builds and
renders a detailed surface: finite pixels that vary across one face, where a plain material
renders that face in one flat colour; the repeating reliefs repeat at the scale of that cube
(``examples/gallery/defaults.py`` shows them all)."""

import tempfile
from pathlib import Path

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import generators
from bumpkit.addon.exr import read_exr
from conftest import registered_addon
from imagetest import nonfinite_pixels

RESOLUTION = (48, 48)
# Luminance spread (standard deviation over the face, exact mode) below which a face counts as flat:
# the plain Principled face has none at all (0.0); the least detailed default, the brick wall
# (a brick is 7 pixels wide here), has 0.017.
FLAT = 0.005


VIEW = 1.6  # metres of the top face the camera sees (inside the 2 m face)


def top_face_scene(key=None, values=None):
    """A new file's cube with generator ``key`` applied (``values`` over its defaults; None: the
    cube's own default material), its top face seen straight down by an orthographic camera
    that sees nothing else, lit by a sun alone."""
    render.reset()
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.active_object
    sun = render.sun((0.4, 0.3, -0.8), strength=3.0)
    if key is not None:
        material, problems = generators.apply([cube], key, values or {}, light=sun)
        assert material is not None and not problems, problems
    render.camera_ortho(VIEW, distance=5.0)
    render.world_color((0.0, 0.0, 0.0))  # only the sun (angle 0): 1 sample is noise-free


def top_face_luminance(key=None):
    """Exact-mode luminance (H, W) of the top face of :func:`top_face_scene`."""
    top_face_scene(key)
    rgb = render.render(exact=True, resolution=RESOLUTION).rgb
    assert nonfinite_pixels(rgb) == (0, 0), key
    return rgb @ np.float32([0.2126, 0.7152, 0.0722])


def test_a_plain_face_is_flat():
    assert top_face_luminance().std() < FLAT / 10


@pytest.mark.parametrize("key", [g.key for g in generators.generators()])
def test_each_default_renders_detail_on_a_default_cube(key):
    with registered_addon():
        luminance = top_face_luminance(key)
    assert luminance.max() > 0.02, f"{key}: (nearly) black"
    assert luminance.std() > FLAT, f"{key}: a flat face (std {luminance.std():.4f})"


# The reliefs that repeat a cell (rivets, holes, the parallax demo) repeat at most every REPEAT_M
# on a default cube, so each 2 m face shows at least two of them along each side. 96 px over the
# 1.6 m view: 60 px a metre, so the defaults' cells (0.5 m rivets, 2/3 m holes, 1 m demo
# reliefs) span whole pixels.
REPEAT_M = 1.05
NORMALS_RESOLUTION = 96


def top_face_normals(key, values=None):
    """The shading normal's X and Y (H, W, 2) over the top face of :func:`top_face_scene`
    (Cycles' Normal pass, exact mode)."""
    top_face_scene(key, values)
    bpy.context.scene.view_layers[0].use_pass_normal = True
    with tempfile.TemporaryDirectory(prefix="bumpkit-looks-") as folder:
        path = Path(folder) / "normals.exr"
        render.render_to_file(path, exact=True, resolution=(NORMALS_RESOLUTION, NORMALS_RESOLUTION))
        channels, _ = read_exr(path)
    return np.stack([next(pixels for name, pixels in channels.items() if name.endswith(f"Normal.{axis}"))
                     for axis in "XY"], -1).astype(np.float64)


def repeat_pixels(field, axis, longest):
    """The shortest shift (pixels, 1..``longest``) along ``axis`` at which ``field`` (H, W, C)
    matches itself again (correlation over the overlap above 0.7, after it fell below 0.3 on
    the way there), or None."""
    fallen = False
    for shift in range(1, longest + 1):
        a = np.take(field, range(field.shape[axis] - shift), axis=axis)
        b = np.take(field, range(shift, field.shape[axis]), axis=axis)
        a, b = a - a.mean((0, 1)), b - b.mean((0, 1))
        correlation = (a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum())
        fallen |= correlation < 0.3
        if fallen and correlation > 0.7:
            return shift
    return None


@pytest.mark.parametrize("key", ["parallax", "raytraced_pattern", "pattern_2d"])
def test_each_repeating_default_repeats_at_the_scale_of_a_default_cube(key):
    with registered_addon():
        normals = top_face_normals(key)
    longest = int(REPEAT_M / VIEW * NORMALS_RESOLUTION)
    repeats = [repeat_pixels(normals, axis, longest) for axis in (1, 0)]
    assert None not in repeats, f"{key}: its relief does not repeat within {REPEAT_M} m on a 2 m cube ({repeats})"
