# SPDX-License-Identifier: GPL-3.0-or-later
"""The cost levers of the brick wall (a baked height, camera rays only) and the cost bench's figures."""

import bpy
import numpy as np
import pytest

import bumpkit
from bumpkit import render
from bumpkit.addon import compat
from bumpkit.addon import generators as gen
from bumpkit.addon.bench import cost
from bumpkit.node_groups import brick_wall


@pytest.fixture
def addon():
    bumpkit.register()
    yield
    bumpkit.unregister()


def _bakes():
    return sorted(i.name for i in bpy.data.images if i.get("bumpkit_tag") == brick_wall.BAKE_KIND)


def test_baked_height_is_reused_rebaked_on_change_and_never_takes_a_users_image(addon):
    plane = render.uv_plane()
    users_image = bpy.data.images.new("Bumpkit Brick Wall Height 512", 4, 4)  # a user's image, same stem
    material, _ = gen.apply([plane], "brick_wall", {"Height": "512"}, backend="NODES")
    first = _bakes()
    assert len(first) == 1 and users_image.name in bpy.data.images
    gen.apply([plane], "brick_wall", {"Height": "512", "Depth": 0.04}, backend="NODES")
    assert _bakes() == first  # the height did not change: no new bake
    material.bumpkit.brick_wall.bricks_x = 5.0
    second = _bakes()
    assert len(second) == 1 and second != first  # re-baked; the unused old bake is gone
    assert bpy.data.images.get("Bumpkit Brick Wall Height 512") == users_image  # untouched
    assert users_image.size[0] == 4
    material.bumpkit.brick_wall.height = "PROCEDURAL"
    assert _bakes() == second  # still used by nothing but kept until the next bake or clean-up


def test_bake_matches_the_procedural_height_within_the_bake_resolution():
    bake = next(cost.bake_rows((1024,)))["metrics"]  # the brick bake's row (the demo bake's comes next)
    # the bilinear read smooths the hard mortar edge over one bake texel (a quarter of a texel of
    # the 256² reference map); elsewhere the baked height is the procedure's. The sidebar's brick
    # (24 × 60 per tile) has a joint only 1.7 bake texels wide, so more than 1 % of the points lie
    # on a smoothed edge: the height's p99 is an edge's (0.32), the traced UV stays within a texel
    assert bake["hit_uv_error_texels_p99"] < 0.5
    assert bake["height_error_p99"] < 0.4


def _camera_image(**options):
    render.reset()
    plane = render.uv_plane(2.0)
    render.sun((-0.3, 0.5, -0.8))
    render.world_color((0.5, 0.5, 0.5))
    render.camera_ortho(2.0, view_deg=40.0)
    brick_wall.brick_wall_material(obj=plane, **options)
    return render.render(resolution=(32, 32), samples=1).rgb


def test_camera_rays_only_keeps_what_the_camera_sees():
    traced = _camera_image()
    lever = _camera_image(camera_rays_only=True)
    material = bpy.data.materials["Brick Wall"]
    assert any(n.bl_idname == "ShaderNodeLightPath" for n in material.node_tree.nodes)
    # the sky's light on the plane comes back alike; only the camera ray matters here
    assert np.abs(lever - traced).max() < 1e-4
    plain = _camera_image(camera_rays_only=True, depth=0.0)
    assert np.abs(plain - traced).max() > 0.05  # the comparison can tell a flat wall from a traced one


def test_bake_options_are_checked():
    material = bpy.data.materials.new("Wall")
    with pytest.raises(ValueError, match="bake_size=7"):
        brick_wall.build_brick_wall(material, bake_size=7)


def test_node_counts_see_nested_groups():
    tree = bpy.data.node_groups.new("Inner", "ShaderNodeTree")
    tree.nodes.new("ShaderNodeMath")
    tree.nodes.new("ShaderNodeMath")
    outer = compat.new_material("Counted").node_tree
    outer.nodes.clear()
    for _ in range(3):
        outer.nodes.new("ShaderNodeGroup").node_tree = tree
    assert cost.count_nodes(outer, expanded=False) == 3 + 2
    assert cost.count_nodes(outer, expanded=True) == 3 + 3 * 2


def test_uv_error_is_zero_for_the_truth_and_counts_texels():
    rng = np.random.default_rng(1)
    flat = rng.random((500, 2), dtype=np.float32)
    depth = []
    truth = cost.truth_uv(cost.height_function("demo", depth), flat, depth[0])
    assert cost.uv_error(truth, flat, "demo")["uv_error_texels_p99"] < 1e-3
    shifted = truth + np.float32([2.0 / cost.TEXELS, 0.0])
    assert cost.uv_error(shifted, flat, "demo")["uv_error_texels_p95"] == pytest.approx(2.0, abs=1e-3)


def test_every_heavier_case_changes_an_option_its_generator_shows(addon):
    """A generator case's values change at least one option the sidebar shows for them (an
    option the chosen mode hides, such as the SPS paint's Samples under the flake paint,
    changes nothing)."""
    for case, spec in cost.CASES.items():
        if spec["kind"] != "generator" or not spec["values"]:
            continue
        generator = gen.get(spec["key"])
        defaults = generator.defaults()
        values = defaults | spec["values"]
        shown = generator.shown(values) if generator.shown else {option.name for option in generator.options}
        changed = [name for name in spec["values"] if name in shown and values[name] != defaults[name]]
        assert changed, f"{case}: none of {sorted(spec['values'])} is a shown option changed from its default"
