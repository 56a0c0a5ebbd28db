# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar's Search option (Linear | Cone) on Parallax from image and the brick wall's baked
height: the cone group is built, its cone map baked by numpy, cached, re-baked on change, dropped
when unused, and images the artist made are never touched."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import generators as gen
from bumpkit.addon.core import cone
from bumpkit.addon.images import first_channel, float_image
from bumpkit.addon.generators import brick_wall as brick_wall_generator
from bumpkit.node_groups import brick_wall, pom


def cone_maps():
    return sorted(i.name for i in bpy.data.images if i.get("bumpkit_tag") == pom.CONE_MAP_KIND)


def nested_groups(group):
    """Names of every group used inside ``group``, nested ones too."""
    found = set()
    for node in group.nodes:
        inner = getattr(node, "node_tree", None)
        if inner is not None and inner.name not in found:
            found |= {inner.name} | nested_groups(inner)
    return found


def hills(size=32, shift=0.0):
    y, x = np.mgrid[0:size, 0:size] / size
    return (0.5 + 0.4 * np.sin(2 * np.pi * (x + shift)) * np.cos(2 * np.pi * y)).astype(np.float32)


def test_parallax_search_cone_traces_a_cached_cone_map_and_drops_it_when_unused(addon):
    plane = render.uv_plane(size=2.0)
    height = float_image("Artist height", hills())
    look_alike = float_image("Artist height Cones 0123456789", hills())  # the artist's own: never touched
    values = {"Height Image": height, "Max Steps": 8, "Search": "cone"}
    material, problems = gen.apply([plane], "parallax", values)
    assert problems == []
    (name,) = cone_maps()
    image = bpy.data.images[name]
    group = bpy.data.node_groups[f"Bumpkit POM ({material.name})"]
    inside = nested_groups(group)
    assert pom.CONE_STAGE_GROUP_NAME in {n.split(" [")[0] for n in inside} or any("Cone Stage" in n for n in inside)
    assert f"Bumpkit Cones {name}" in inside
    packed = np.empty((32, 32, 4), np.float32)
    image.pixels.foreach_get(packed.ravel())
    np.testing.assert_array_equal(packed[::-1, :, 0], first_channel(height))
    np.testing.assert_array_equal(packed[::-1, :, 1], cone.cone_ratios(first_channel(height), wrap=True))
    assert image.packed_file is not None

    # another option: the same cone map; other pixels: a new one, the old one gone
    gen.apply([plane], "parallax", {**values, "Max Steps": 12})
    assert cone_maps() == [name]
    height.pixels.foreach_set(np.repeat(hills(shift=0.25)[::-1, :, None], 4, -1).ravel())
    gen.apply([plane], "parallax", values)
    (other,) = cone_maps()
    assert other != name
    # back to linear: no cone map, no group reading one; the artist's images stay
    gen.apply([plane], "parallax", {**values, "Search": "linear"})
    assert cone_maps() == []
    assert not [g.name for g in bpy.data.node_groups if "Cone" in g.name]
    assert {"Artist height", look_alike.name} <= set(bpy.data.images.keys())


def test_parallax_search_cone_needs_a_height_image_on_nodes(addon, tmp_path):
    plane = render.uv_plane(size=2.0)
    with pytest.raises(ValueError, match=r"Search='cone' with no Height Image: allowed is a Height Image on the Nodes"):
        gen.apply([plane], "parallax", {"Search": "cone"})
    from bumpkit.addon.exr import write_exr

    write_exr(tmp_path / "h.exr", {"Y": hills()})
    image = bpy.data.images.load(str(tmp_path / "h.exr"))
    with pytest.raises(ValueError, match=r"Search='cone' with the OSL backend: allowed is a Height Image on the Nodes"):
        gen.apply([plane], "parallax", {"Search": "cone", "Height Image": image}, backend="OSL")
    assert plane.active_material is None and cone_maps() == []


@pytest.mark.slow
def test_brick_wall_baked_height_searched_by_cones(addon):
    generator = brick_wall_generator.GENERATORS[0]
    gen.register_generator(generator)
    plane = render.uv_plane(size=2.0)
    values = {"Height": "512", "Search": "cone", "Max Steps": 8}
    material, problems = gen.apply([plane], "brick_wall", values)
    assert problems == []
    (name,) = cone_maps()
    tracer = bpy.data.node_groups[f"{material.name} Tracing"]
    assert f"Bumpkit Cones {name}" in nested_groups(tracer)
    baked = [i for i in bpy.data.images if i.get("bumpkit_tag") == brick_wall.BAKE_KIND]
    assert len(baked) == 1 and bpy.data.images[name].size[:] == (512, 512)
    gen.apply([plane], "brick_wall", {**values, "Max Steps": 12})
    assert cone_maps() == [name]  # reused
    gen.apply([plane], "brick_wall", {**values, "Mortar": 0.05})
    assert len(cone_maps()) == 1 and cone_maps() != [name]  # re-baked for the new height
    gen.apply([plane], "brick_wall", {**values, "Height": "PROCEDURAL"})  # the procedure: searched linearly
    assert cone_maps() == []
    with pytest.raises(ValueError, match=r"search='cone' with bake_size=0: allowed is a baked height"):
        brick_wall.build_brick_wall(material, search="cone")


def test_the_cone_map_cache_is_keyed_by_the_bake_kind():
    """A relaxed bake of a height is another cached image than its conservative bake; the same
    kind again is the same image; an unknown kind is refused before anything is baked."""
    heights = hills()
    heights[10, 4:28] = 1.0  # a wall, so that the relaxed cones differ from the conservative ones
    height = float_image("Artist height", heights)
    conservative = pom.cone_map_image(height, owner="M")
    relaxed = pom.cone_map_image(height, owner="M", kind="relaxed")
    assert relaxed != conservative and pom.cone_map_image(height, owner="M", kind="relaxed") == relaxed
    assert cone_maps() == sorted([conservative.name, relaxed.name])
    packed = np.empty((32, 32, 4), np.float32)
    relaxed.pixels.foreach_get(packed.ravel())
    np.testing.assert_array_equal(packed[::-1, :, 1], cone.cone_ratios(first_channel(height), kind="relaxed"))
    with pytest.raises(ValueError, match=r"^kind='loose': allowed are conservative, relaxed$"):
        pom.cone_map_image(height, kind="loose")
    assert len(cone_maps()) == 2
