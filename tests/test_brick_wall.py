# SPDX-License-Identifier: GPL-3.0-or-later
"""Brick as the tracer's height source, and the one-click Brick wall material."""

import math

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.bench import brick as bench
from bumpkit.addon.core import brick as core
from bumpkit.addon.core import pom
from bumpkit.node_groups import pom as pom_groups
from bumpkit.node_groups.brick import ensure as brick_group
from bumpkit.node_groups.brick_wall import brick_wall_material
from bumpkit.node_groups.graph import count_nodes
from imagetest import nonfinite_pixels
from scenes import early_out_self_shadow, material_outputs, sunlit_wall

VALUES = dict(bricks_x=4, bricks_y=8, mortar=0.125, bevel=1 / 512, tilt=0.2, seed=4)


def _wall_scene(view_deg, *, steps=16, engine_aovs=True, **options):
    plane = render.uv_plane(2.0)
    material = brick_wall_material(obj=plane, min_steps=8, max_steps=steps, depth=0.05, aovs=engine_aovs,
                                   **{**VALUES, **options})
    uv = material.node_tree.nodes.new("ShaderNodeUVMap")
    render.aov_output(material.node_tree, uv.outputs["UV"], "uv")
    render.sun((0.3, -0.4, -1.0))
    render.world_color((0.05, 0.05, 0.05))
    render.camera_ortho(2.0, view_deg=view_deg, azimuth_deg=30.0)
    return material


def _trace(uv0, view, **options):
    views = np.tile(np.asarray(view, np.float32), (len(uv0), 1))
    return pom.trace(lambda q: core.brick_height(q[:, 0], q[:, 1], **VALUES), uv0, views, depth=0.05,
                     min_steps=8, max_steps=16, **options)


def test_brick_traced_by_nodes_matches_numpy_trace_of_brick_height():
    """Cycles: the Brick wall's tracer on the brick height equals core.pom.trace on
    core.brick.brick_height, fed the same surface UVs and the view the renderer used; ids at the
    traced UV agree.

    The renderer's tangent-space view is fitted from the render (two numbers: the parallax
    offset per unit of height, over all pixels): bpy 5.3's differs from the exact camera
    direction by about 5e-5 relative (4.2: 1e-7), which alone moves traced UVs by up to 1.2e-5.
    With the fitted view every pixel matched to 1.2e-7 UV on both versions (measured)."""
    _wall_scene(60.0)
    result = render.render(aovs={"uv": "COLOR", "traced_uv": "COLOR", "traced_height": "VALUE", "brick_id": "VALUE",
                                 "brick_mask": "VALUE"}, resolution=(48, 48))
    covered = result.alpha > 0.5
    assert covered.sum() > 800
    uv0 = result.aovs["uv"][..., :2][covered]
    rendered_uv = result.aovs["traced_uv"][..., :2][covered]
    rendered_h = result.aovs["traced_height"][covered]
    # the renderer's parallax per unit of height: traced_uv = uv0 + (h - 1) · p
    nominal = bench.view_vector(60.0)
    down = (rendered_h < 0.99).astype(np.float64)
    assert down.sum() > 100
    drop = (rendered_h.astype(np.float64) - 1.0) * down
    p = (rendered_uv - uv0).astype(np.float64).T @ drop / (drop @ drop)
    p_nominal = 0.05 * nominal[:2] / nominal[2]
    assert np.allclose(p, p_nominal, rtol=2e-4, atol=0), (p, p_nominal)
    xy = p / 0.05
    view = np.append(xy, 1.0) / math.sqrt(1.0 + xy @ xy)
    traced = _trace(uv0, view)
    error = np.abs(rendered_uv - traced.uv).max(-1)
    # DESIGN's rule: at most 0.1 % of the pixels may take the other branch of a float32 near-tie,
    # every other pixel is held to 1e-6 UV
    differ = error > 1e-6
    assert differ.mean() <= 0.001, (differ.sum(), np.sort(error)[-5:])
    if differ.any():  # near-ties: a few-ulp nudge of the surface UV reproduces the render there
        rng = np.random.default_rng(7)
        closest = np.full(differ.sum(), np.inf)
        for _ in range(16):
            nudge = (rng.integers(-3, 4, size=(differ.sum(), 2)) * 6e-8).astype(np.float32)
            again = _trace(uv0[differ] + nudge, view).uv - nudge
            closest = np.minimum(closest, np.abs(rendered_uv[differ] - again).max(-1))
        assert np.all(closest <= 1e-6), closest
    field = core.brick_field(traced.uv[:, 0], traced.uv[:, 1], **VALUES)
    same = ~differ
    assert np.array_equal(result.aovs["brick_id"][covered][same], field["id"][same])
    assert np.array_equal(result.aovs["brick_mask"][covered][same], field["mask"][same])
    # the relief really moved the UVs (parallax), by up to depth · tan(60°)
    shift = np.abs(traced.uv - uv0).max(-1)
    assert 0.02 < shift.max() <= 0.05 * math.tan(math.radians(60.0)) + 1e-4


def test_wall_material_builds_only_what_the_options_need_and_rebuilds_in_place():
    plane = render.uv_plane(2.0)
    material = brick_wall_material(obj=plane, max_steps=8, **VALUES)
    assert "Light Direction" not in bpy.data.node_groups["Brick Wall Tracing"].interface.items_tree
    height = bpy.data.node_groups["Brick Wall Height"]
    assert [i.name for i in height.interface.items_tree if i.in_out == "OUTPUT"] == ["Height"]
    lean, full = count_nodes(height), count_nodes(bpy.data.node_groups["Brick Wall Brick"])
    assert lean["ShaderNodeTexWhiteNoise"] == 1 and full["ShaderNodeTexWhiteNoise"] == 2
    shadowed = brick_wall_material(obj=plane, max_steps=8, self_shadow=True, shadow_steps=4, **VALUES)
    assert shadowed == material and plane.data.materials[0] == material
    assert "Light Direction" in bpy.data.node_groups["Brick Wall Tracing"].interface.items_tree
    assert len([m for m in bpy.data.materials if m.name.startswith("Brick Wall")]) == 1
    with pytest.raises(ValueError, match="Depth=2"):
        brick_wall_material(depth=2.0)
    with pytest.raises(ValueError, match="mortar=-0.1"):
        brick_wall_material(mortar=-0.1)


def test_wall_renders_finite_at_grazing_views_and_shades_bricks_and_mortar(engine):
    """Principled shading with per-brick colour, mortar colour/roughness and self-shadow: NaN-free
    from head-on down to 88° (Cycles) / 80° (EEVEE, one compile); bricks differ from the mortar."""
    material = _wall_scene(0.0, steps=8, engine_aovs=True, self_shadow=True, shadow_steps=4,
                           mortar_color=(0.9, 0.9, 0.9))
    aovs = {"brick_mask": "VALUE"}
    views = (0.0, 75.0, 88.0) if engine == "cycles" else (80.0,)
    for view_deg in views:
        render.camera_perspective(view_deg, azimuth_deg=30.0, distance=2.5, fov_deg=70.0)
        result = render.render(aovs=aovs, engine=engine, resolution=(40, 40), samples=4 if engine == "cycles" else 1)
        covered = result.alpha > 0.5
        assert covered.sum() > 10, (view_deg, covered.sum())
        assert nonfinite_pixels(result.combined) == (0, 0)
        mask = result.aovs["brick_mask"]
        brick, mortar = covered & (mask > 0.5), covered & (mask < 0.5)
        if view_deg == 0.0:
            luminance = result.combined[..., :3].mean(-1)
            assert luminance[mortar].mean() > luminance[brick].mean()  # light mortar, dark bricks
    assert material.node_tree.nodes  # still built


def test_brick_height_group_is_a_valid_tracer_height_source():
    from bumpkit.node_groups.normals import check_height_group
    from bumpkit.node_groups.pom import ensure as ensure_pom_group

    group = brick_group("Brick H", height_only=True, **VALUES)
    assert check_height_group(group) == group
    tracer = ensure_pom_group(group, max_steps=4)
    assert count_nodes(tracer)["ShaderNodeTexWhiteNoise"] == 1 + 4 + 1  # one per height sample (no refine: 1)


def test_brick_wall_generator_applies_and_follows_a_light():
    import bumpkit
    from bumpkit.addon import generators as gen
    from bumpkit.addon.generators import brick_wall

    generator = brick_wall.GENERATORS[0]
    gen.register_generator(generator)
    bumpkit.register()
    try:
        plane = render.uv_plane(2.0)
        sun = render.sun((0.0, 0.6, -0.8))
        material, problems = gen.apply([plane], "brick_wall", {"Bricks X": 6.0, "Max Steps": 8, "Shadow Steps": 4},
                                       light=sun)
        assert problems == [] and plane.active_material == material
        assert bpy.data.node_groups[f"{material.name} Brick"].interface.items_tree["Bricks X"].default_value == 6
        bpy.context.view_layer.update()
        tree = material.node_tree
        trace = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup" and "Light Direction" in n.inputs)
        assert tree.animation_data is not None and len(tree.animation_data.drivers) == 3
        bpy.context.scene.frame_set(1)  # drivers evaluate on a frame change
        # the tracer's light direction points towards the sun, which shines along (0, 0.6, -0.8)
        light = tuple(trace.inputs["Light Direction"].default_value)
        assert np.allclose(light, (0.0, -0.6, 0.8), atol=1e-6), light
        with pytest.raises(ValueError, match="Mortar=2"):
            gen.apply([plane], "brick_wall", {"Mortar": 2.0})
        assert trace.name in material.node_tree.nodes  # the failed apply changed nothing
        # the sidebar's wall lays joints of one width by default, and its seed is a whole number
        group = bpy.data.node_groups[f"{material.name} Brick"]
        assert material.bumpkit.brick_wall.equal_joints is True
        assert group.interface.items_tree["Equal Joints"].default_value is True
        properties = material.bumpkit.brick_wall.bl_rna.properties
        assert properties["seed"].type == "INT" and properties["equal_joints"].type == "BOOLEAN"
        material.bumpkit.brick_wall.seed = 7
        group = bpy.data.node_groups[f"{material.name} Brick"]  # rebuilt in place
        assert group.interface.items_tree["Seed"].default_value == 7
    finally:
        bumpkit.unregister()


def test_self_shadow_darkens_the_side_away_from_a_low_light():
    """The same wall, head-on, lit by a sun 17° above the horizon with a black world (so the
    render is deterministic): with self-shadowing no pixel gets brighter, and the pixels the
    tracer calls shadowed get much darker (the base colour is scaled by the shadow factor;
    measured: to 4 % of the unshadowed brightness)."""
    plane = render.uv_plane(2.0)
    along = np.float32([0.95, 0.0, -0.3]) / np.linalg.norm([0.95, 0.0, -0.3])  # the sun's rays
    render.sun(tuple(along))
    render.world_color((0.0, 0.0, 0.0))
    render.camera_ortho(2.0)
    images = {}
    for shadow in (False, True):
        material = brick_wall_material(obj=plane, max_steps=8, depth=0.05, self_shadow=shadow, shadow_steps=8,
                                       light_direction=tuple(-along), **{**VALUES, "tilt": 0.0})
        aovs = {}
        if shadow:
            trace = next(n for n in material.node_tree.nodes if "Light Direction" in getattr(n, "inputs", {}))
            render.aov_output(material.node_tree, trace.outputs["Shadow"], "shadow")
            aovs = {"shadow": "VALUE"}
        images[shadow] = render.render(aovs=aovs, resolution=(32, 32))
    lit, shaded = images[False].combined[..., :3], images[True].combined[..., :3]
    covered = images[True].alpha > 0.5
    assert covered.all() and nonfinite_pixels(shaded) == (0, 0)
    assert np.all(shaded <= lit + 1e-6)
    factor = images[True].aovs["shadow"]
    dark = factor < 0.5
    assert 0.02 < dark.mean() < 0.5, dark.mean()  # the mortar and bevels behind each brick, seen from the light
    brightness_lit, brightness_shaded = lit.mean(-1), shaded.mean(-1)
    assert np.all(brightness_shaded[dark] < 0.1 * brightness_lit[dark])
    assert np.array_equal(shaded[factor == 1.0], lit[factor == 1.0])


def test_step_tracer_stops_early_in_cycles_and_renders_the_one_chain_image():
    """The step tracer (a bevel: no exact tracing) gets Cycles' early-out tree too: one Mix
    Shader per stop of ``pom.early_out_stops``, EEVEE's output the one chain, and the same pixels
    as the one chain where rays hit before, between and after the stops (a deep wall at 70°)."""
    options = dict(depth=0.08, tracing="steps", min_steps=4, max_steps=16, self_shadow=True, shadow_steps=3,
                   bricks_x=6, bricks_y=12, mortar=0.2, bevel=0.1, tilt=0.5, height_variance=0.5, mortar_depth=0.9)
    plane = sunlit_wall(70.0)
    options["self_shadow"] = early_out_self_shadow(lambda: brick_wall_material("Wall", obj=plane, **options),
                                                   "brick steps", 16, 3)
    if options["self_shadow"] is None:  # this Blender builds the step tracer's one chain only
        return
    images = {}
    for early_out in (True, False):
        material = brick_wall_material(f"Wall {early_out}", obj=plane, early_out=early_out, **options)
        images[early_out] = render.render(resolution=(48, 48)).combined
        outputs = material_outputs(material)
        if not early_out:
            assert list(outputs) == ["ALL"]
            continue
        assert sorted(outputs) == ["CYCLES", "EEVEE"]
        mix, facs = outputs["CYCLES"].inputs["Surface"].links[0].from_node, []
        while mix.bl_idname == "ShaderNodeMixShader":
            facs.append(mix.inputs[0].links[0].from_socket.name)
            mix = mix.inputs[2].links[0].from_node
        assert facs == [f"Go {k}" for k in pom_groups.early_out_stops(16)] == ["Go 4", "Go 6", "Go 8", "Go 10"]
        assert mix == outputs["EEVEE"].inputs["Surface"].links[0].from_node
    difference = np.abs(images[True] - images[False]).max(-1)
    assert difference.max() <= 1e-6, ((difference > 1e-6).sum(), difference.max())
