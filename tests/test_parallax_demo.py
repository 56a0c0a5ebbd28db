# SPDX-License-Identifier: GPL-3.0-or-later
"""The Parallax generator's demo relief (no Height Image): baked once into a shared float image
that traces like the relief's formula, and dropped when no material reads it any more."""

import bpy
import numpy as np

from bumpkit import render
from bumpkit.addon import generators as gen
from bumpkit.addon.core import pom as pom_core
from bumpkit.addon.images import float_image
from bumpkit.node_groups import pom
from bumpkit.node_groups.tags import TAG


def demo_bakes():
    return [image for image in bpy.data.images if image.get(TAG) == pom.DEMO_BAKE_KIND]


def test_the_demo_relief_is_baked_once_traces_like_its_formula_and_goes_when_unused(addon):
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(50.0, azimuth_deg=-60.0, distance=3.0, fov_deg=40.0)
    render.sun((0.5, 0.3, -0.6), strength=3.0)
    render.world_color((0.2, 0.2, 0.22))
    other = render.uv_plane(size=2.0, name="Other", location=(0.0, 0.0, -5.0))  # out of view
    material, _ = gen.apply([plane], "parallax", {"Demo Tiles": 2})
    second, _ = gen.apply([other], "parallax", {}, new=True)
    bakes = demo_bakes()
    assert len(bakes) == 1  # one bake for every material and any Demo Tiles
    size = pom.DEMO_BAKE_TEXELS
    assert tuple(bakes[0].size) == (size, size)
    pixels = np.empty(size * size * 4, np.float32)
    bakes[0].pixels.foreach_get(pixels)
    assert np.abs(pixels.reshape(size, size, 4)[::-1, :, :2] - pom_core.demo_bake(size)).max() < 1e-6

    options = dict(exact=True, resolution=(64, 48))
    baked = render.render(**options).rgb
    material.bumpkit.parallax.demo_height = "PROCEDURAL"
    procedural = render.render(**options).rgb
    difference = np.abs(baked - procedural).max(-1)
    # the block's walls stay hard (its edge distance is baked); the dome's and the ramp's creases
    # are read bilinearly (here at most 0.002 apart)
    assert procedural.max() > 0.05 and difference.max() < 0.01 and difference.mean() < 1e-4, \
        (difference.max(), difference.mean())

    assert len(demo_bakes()) == 1  # the other material still reads it
    image = float_image("Heights", np.full((8, 8), 0.5, np.float32))
    second.bumpkit.parallax.height_image = image
    assert demo_bakes() == []  # nothing reads it any more: gone, with the groups that read it
    assert not [g for g in bpy.data.node_groups if g.name.startswith("Bumpkit Demo Height Baked")]
