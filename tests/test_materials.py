# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar's generators on real objects: they build, render finite images and stay editable."""

import json

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import generators as gen
from bumpkit.addon.generators import materials
from imagetest import nonfinite_pixels
from scenes import plane_grid


def lit_plane():
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(45.0, azimuth_deg=-90.0, distance=3.0, fov_deg=45.0)
    render.sun((0.3, 0.4, -1.0), strength=3.0)
    render.world_color((0.2, 0.2, 0.22))
    return plane


def test_every_generator_is_registered_with_its_options(addon):
    keys = [g.key for g in gen.generators()]
    assert keys == ["brick_wall", "parallax", "roughened", "brushed_metal", "micro_paint", "pattern_2d",
                    "raytraced_pattern"]
    settings = bpy.types.Material.bl_rna.properties["bumpkit"].fixed_type
    for generator in gen.generators():
        group = settings.properties[generator.key].fixed_type
        for option in generator.options:
            prop = group.properties[gen.identifier(option.name)]
            assert prop.name == option.name
            if isinstance(option, gen.Choice):
                assert prop.default == option.default
            elif prop.type == "FLOAT" and not prop.is_array:
                assert (prop.hard_min, prop.default, prop.hard_max) == pytest.approx(
                    (option.min, option.default, option.max), rel=1e-6)


@pytest.mark.parametrize("key, values, backend", [
    ("parallax", {"Max Steps": 8, "Shadows": True}, "NODES"),
    ("roughened", {"Max Steps": 8, "Patch Size": "9"}, "NODES"),
    ("brick_wall", {}, "NODES"),
    ("brushed_metal", {"Samples": "3", "Brush": "RADIAL"}, "NODES"),
    ("micro_paint", {"Samples": "3"}, "NODES"),
    ("pattern_2d", {}, "NODES"),
    ("raytraced_pattern", {"Pattern": "rivets"}, "OSL"),
])
def test_generators_render_finite_images(addon, key, values, backend):
    plane = lit_plane()
    material, problems = gen.apply([plane], key, values, backend=backend)
    assert problems == [] and plane.active_material == material
    result = render.render(exact=False, samples=2, resolution=(24, 24), osl=backend == "OSL")
    assert nonfinite_pixels(result.combined) == (0, 0)
    lit = result.rgb[result.alpha > 0.5]
    assert lit.size and lit.max() > 0.02  # never a black material


def test_brushed_metal_settings_rebuild_the_group_in_place(addon):
    plane = lit_plane()
    users_own = bpy.data.node_groups.new("Bumpkit SPS Patch of mine", "ShaderNodeTree")  # unused, like a stale patch
    material, _ = gen.apply([plane], "brushed_metal", {"Samples": "3"})
    group_names = {g.name for g in bpy.data.node_groups}
    material.bumpkit.brushed_metal.samples = "9"
    material.bumpkit.brushed_metal.samples = "3"
    assert {g.name for g in bpy.data.node_groups} == group_names  # rebuilt in place, no copies
    assert users_own.name in group_names  # a group Bumpkit did not make is never removed
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    material.bumpkit.brushed_metal.angle = 30.0
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    assert node.inputs["Angle"].default_value == pytest.approx(30.0)


def test_raytraced_pattern_shadows_follow_the_light(addon):
    plane = lit_plane()
    sun = next(o for o in bpy.data.objects if o.type == "LIGHT")
    material, _ = gen.apply([plane], "raytraced_pattern", {"Pattern": "rivets", "Shadows": True}, light=sun)
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    bpy.context.scene.frame_set(1)
    evaluated = material.evaluated_get(bpy.context.evaluated_depsgraph_get()).node_tree.nodes[node.name]
    towards = -np.array([0.3, 0.4, -1.0]) / np.linalg.norm([0.3, 0.4, -1.0])
    assert np.allclose(evaluated.inputs["Light"].default_value, towards, atol=1e-5)
    assert materials.RAYTRACED_PATTERN.uses_light


def test_osl_only_pattern_on_nodes_is_refused_with_the_reason(addon):
    plane = lit_plane()
    with pytest.raises(ValueError, match="torus"):
        gen.apply([plane], "raytraced_pattern", {"Pattern": "chain_mail"}, backend="NODES")
    assert not bpy.data.materials  # refused before anything was made
    material, _ = gen.apply([plane], "raytraced_pattern", {"Pattern": "rivets"}, backend="NODES")
    nodes_before = sorted(n.bl_idname for n in material.node_tree.nodes)
    material.bumpkit.raytraced_pattern.pattern = "chain_mail"  # from the sidebar: a note, no change
    assert "torus" in material.bumpkit.problem
    assert sorted(n.bl_idname for n in material.node_tree.nodes) == nodes_before
    material.bumpkit.raytraced_pattern.pattern = "knurling"
    assert material.bumpkit.problem == ""


def test_roughened_heightmap_rebakes_only_when_its_patches_change(addon):
    plane = lit_plane()
    heights = bpy.data.images.new("Heights", 16, 16, float_buffer=True)
    heights.pixels.foreach_set(np.full(16 * 16 * 4, 0.5, np.float32))
    material, _ = gen.apply([plane], "roughened", {"Height Image": heights, "Max Steps": 8, "Patch Size": "9"})
    patches = bpy.data.images[f"Bumpkit DSPatchmap ({material.name})"]
    assert tuple(patches.size) == (36, 36)  # 4 × 4 patches of 9²
    material.bumpkit.roughened.intensity = 0.2  # no new bake
    assert bpy.data.images[f"Bumpkit DSPatchmap ({material.name})"] == patches
    material.bumpkit.roughened.patch_size = "17"
    assert tuple(bpy.data.images[f"Bumpkit DSPatchmap ({material.name})"].size) == (68, 68)
    assert len([i for i in bpy.data.images if i.name.startswith("Bumpkit DSPatchmap")]) == 1
    result = render.render(exact=False, samples=2, resolution=(24, 24))
    assert nonfinite_pixels(result.combined) == (0, 0) and result.rgb.max() > 0.02


FAST = {"brick_wall": {"Max Steps": 8, "Shadow Steps": 4}, "parallax": {"Max Steps": 8, "Shadows": True},
        "roughened": {"Max Steps": 8, "Patch Size": "9"}, "brushed_metal": {"Samples": "3"},
        "micro_paint": {"Samples": "3"}, "pattern_2d": {}, "raytraced_pattern": {"Shadows": True}}


def test_a_saved_file_with_every_generator_renders_the_same_after_reload(addon, tmp_path, capfd):
    keys = [g.key for g in gen.generators()]
    assert sorted(FAST) == sorted(keys)
    sun = render.sun((0.3, 0.4, -1.0), strength=3.0)
    for plane, key in zip(plane_grid(keys, view_deg=30.0, azimuth_deg=-90.0), keys):
        gen.apply([plane], key, FAST[key], backend="NODES", light=sun)
    render.world_color((0.2, 0.2, 0.22))
    options = dict(exact=True, resolution=(8 * len(keys), 8))
    before = render.render(**options).combined
    assert "out of SVM stack" not in capfd.readouterr().out  # Cycles replaces such a shader by black
    path = tmp_path / "every generator.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    after = render.render(**options).combined
    assert nonfinite_pixels(before) == (0, 0)
    for index, key in enumerate(keys):  # every generator shows up, and the same after the reload
        cell = before[:, 8 * index:8 * index + 8]
        assert cell[..., :3].max() > 0.02, key
    assert np.abs(after - before).max() < 1e-6


@pytest.mark.parametrize("key", ["brick_wall", "parallax", "brushed_metal", "pattern_2d", "raytraced_pattern"])
def test_generators_follow_a_uv_map_of_any_name(addon, key):
    plane = lit_plane()
    plane.data.uv_layers[0].name = "Paint"  # not "UVMap"
    gen.apply([plane], key, {k: v for k, v in FAST[key].items() if k != "Shadows"}, backend="NODES")
    flat = render.uv_plane(size=2.0, name="Flat", location=(0.0, 0.0, -5.0))  # out of view: same material
    gen.apply([flat], key, {k: v for k, v in FAST[key].items() if k != "Shadows"}, backend="NODES")
    painted = render.render(exact=False, samples=2, resolution=(24, 24)).rgb
    plane.data.uv_layers[0].name = "UVMap"
    named = render.render(exact=False, samples=2, resolution=(24, 24)).rgb
    assert np.abs(painted - named).max() < 1e-6 and painted.max() > 0.02


def _pom_node(material):
    return next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"
                and n.node_tree.name.startswith("Bumpkit POM"))


def _texel(material):
    node = _pom_node(material)
    return node.inputs["Texel U"].default_value, node.inputs["Texel V"].default_value


def test_normals_read_one_texel_of_the_height_image_and_follow_a_resized_one(addon, tmp_path):
    """A 64 × 32 height image: the normals' neighbours lie 1/64 along U and 1/32 along V, in
    Parallax from image and in the roughened heightmap; the patch heightmap baked without an
    image has its own texel; the OSL script node reads the same. Rebuilding after the image
    file changed size (reload) follows it."""
    from bumpkit.addon.exr import write_exr
    from bumpkit.node_groups import pom

    path = tmp_path / "height.exr"
    write_exr(path, {"Y": np.random.default_rng(3).random((32, 64)).astype(np.float32)})
    image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = "Non-Color"
    plane = lit_plane()
    material, _ = gen.apply([plane], "parallax", {"Height Image": image, "Max Steps": 8})
    assert _texel(material) == pytest.approx((1 / 64, 1 / 32), rel=1e-6)
    roughened, _ = gen.apply([render.uv_plane(name="other")], "roughened",
                             {"Height Image": image, "Max Steps": 8, "Patch Size": "9"})
    assert _texel(roughened) == pytest.approx((1 / 64, 1 / 32), rel=1e-6)
    roughened.bumpkit.roughened.height_image = None  # a heightmap made only of patches: baked at 512²
    assert _texel(roughened) == pytest.approx((1 / materials.PATCH_HEIGHTMAP_TEXELS,) * 2, rel=1e-6)
    _, tree, _ = render.emission_material("osl")
    script = pom.osl_script_node(tree, image=image)
    assert (script.inputs["TexelU"].default_value, script.inputs["TexelV"].default_value) == \
        pytest.approx((1 / 64, 1 / 32), rel=1e-6)

    write_exr(path, {"Y": np.zeros((16, 128), np.float32)})  # the file changes size
    image.reload()
    assert tuple(image.size) == (128, 16)
    material.bumpkit.parallax.max_steps = 9  # any change rebuilds the material and reads the size again
    assert _texel(material) == pytest.approx((1 / 128, 1 / 16), rel=1e-6)


def test_a_mesh_without_uv_map_is_named_and_a_material_it_keeps_still_renders_lit(addon, engine):
    """Applying to a mesh without UV map skips it with one line naming it and the fix; a mesh
    that keeps the material after losing its UV map (or gets it by hand) renders lit, not black
    and not NaN, near the brightness of the same material on a plane with UVs."""
    with_uv = render.uv_plane(size=2.0, name="with", location=(-1.1, 0.0, 0.0))
    without = render.uv_plane(size=2.0, name="without", location=(1.1, 0.0, 0.0))
    without.data.uv_layers.remove(without.data.uv_layers[0])
    material, problems = gen.apply([with_uv, without], "parallax", {"Max Steps": 8})
    assert problems == ["'without' has no UV map: add one (UV > Unwrap) first"]
    assert len(without.data.materials) == 0
    without.data.materials.append(material)
    render.camera_ortho(scale=4.4, view_deg=30.0, azimuth_deg=270.0)
    render.sun((0.3, 0.4, -1.0), strength=3.0)
    render.world_color((0.2, 0.2, 0.22))
    result = render.render(exact=False, samples=4, engine=engine, resolution=(44, 20))
    assert nonfinite_pixels(result.combined) == (0, 0)
    lit_with, lit_without = result.rgb[:, :22].mean(), result.rgb[:, 22:].mean()
    assert lit_without > 0.7 * lit_with and result.rgb[:, 24:42].min() > 0.05, (lit_with, lit_without)


@pytest.mark.parametrize("image", [False, True])
def test_parallax_osl_backend_renders_what_the_node_group_renders(addon, tmp_path, image):
    """The sidebar's Parallax with Backend OSL (Cycles, CPU, OSL) against Backend Nodes: the same
    tracing options, self-shadow towards the sun and silhouette, from a height file or the demo relief
    (repeated Demo Tiles times)."""
    from bumpkit.addon.core import pom as pom_core
    from bumpkit.addon.exr import write_exr

    plane = lit_plane()
    values = {"Max Steps": 16, "Refinement": "secant", "Shadows": True, "Silhouette": True, "Depth": 0.08,
              "Demo Height": "PROCEDURAL"}  # what the OSL script compiles in (the Nodes default reads a bake)
    if image:
        u, v = np.meshgrid((np.arange(64) + 0.5) / 64, (np.arange(48) + 0.5)[::-1] / 48)
        heights = pom_core.demo_height(np.stack([u.ravel(), v.ravel()], -1)).reshape(u.shape)
        write_exr(tmp_path / "height.exr", {"Y": heights})
        values["Height Image"] = bpy.data.images.load(str(tmp_path / "height.exr"))
    light = render.sun((0.9, 0.2, -0.3), strength=3.0)  # low: the relief shadows itself
    images = {}
    for backend in ("NODES", "OSL"):
        material, problems = gen.apply([plane], "parallax", values, backend=backend, light=light)
        assert problems == []
        scripts = [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeScript"]
        assert len(scripts) == (backend == "OSL")
        images[backend] = render.render(resolution=(48, 48), osl=True).combined
    nodes, osl = images["NODES"], images["OSL"]
    assert nonfinite_pixels(osl) == (0, 0) and osl[..., :3].max() > 0.05
    difference = np.abs(nodes - osl).max(-1)
    if image and bpy.app.version < (5, 0, 0):
        # 4.2's image node rounds a texel lookup differently: a few rays near a tie on the hard
        # edges of the relief stop one step apart (0.5 % of pixels here)
        assert difference.mean() < 1e-3 and (difference > 1e-2).mean() < 0.01, difference.mean()
    else:
        assert difference.max() < 1e-5  # both trace in float32, in the same order


def test_parallax_osl_refuses_an_image_without_a_file(addon):
    from bumpkit.addon.images import float_image

    plane = lit_plane()
    generated = float_image("Generated height", np.zeros((8, 8), np.float32))
    with pytest.raises(ValueError, match=r"Height Image='Generated height': the OSL backend reads the image from its"):
        gen.apply([plane], "parallax", {"Height Image": generated}, backend="OSL")
    assert plane.active_material is None  # nothing changed
    material, _ = gen.apply([plane], "parallax", {"Height Image": generated}, backend="NODES")
    assert not [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeScript"]


def _sps_node(material):
    return next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")


@pytest.mark.parametrize("values, options, inputs", [
    ({"Shading": "CLASSIC", "Combine": "max", "Shininess": 20.0}, {"mode": "classic", "combine": "max"},
     {"Shininess": 20.0}),
    ({"Shading": "SPS_EM", "Environment Factor": 0.3}, {"mode": "classic", "environment": "average"},
     {"Environment Factor": 0.3}),
    ({"Shading": "SPS_EM_PER_NORMAL"}, {"mode": "classic", "environment": "per_normal"}, {}),
    ({"Steering": "sine", "Sine Width": 0.5}, {"mask": "sine"}, {"Sine Width": 0.5}),
    ({"Steering": "input", "Mask": 0.25}, {"mask": "input"}, {"Mask": 0.25}),
    ({"Brush": "INPUT", "Direction": (0.0, 1.0, 0.0)}, {"direction": "INPUT"}, {"Direction": (0.0, 1.0, 0.0)}),
    ({"Brush": "LINEAR", "Twist": 45.0, "Centre": (0.2, 0.3, 0.0)}, {"direction": "LINEAR"},
     {"Twist": 45.0, "Centre": (0.2, 0.3, 0.0)}),
])
def test_brushed_metal_reaches_classic_sps_em_steering_and_the_direction_input(addon, values, options, inputs):
    """Every SPS mode is a sidebar setting of Brushed metal, and the sidebar shows the settings it uses."""
    from uilayout import draw_panel

    from bumpkit.addon.ui import panel

    plane = lit_plane()
    environment = bpy.data.images.new("Environment", 16, 8)
    values = {"Samples": "3", **values}
    if "environment" in options:
        values["Environment Image"] = environment
    material, problems = gen.apply([plane], "brushed_metal", values)
    node = _sps_node(material)
    built = json.loads(node.node_tree["bumpkit_options"])
    assert {key: built[key] for key in options} == options
    if "environment" in options:
        assert built["environment_image"] == "Environment"
    for name, value in inputs.items():
        assert tuple(np.atleast_1d(node.inputs[name].default_value)) == pytest.approx(np.atleast_1d(value))
    with bpy.context.temp_override(active_object=plane, object=plane, selected_objects=[plane]):
        drawn = draw_panel(panel.BUMPKIT_PT_sidebar_view3d, bpy.context)
    shown = {entry[2] for entry in drawn if entry[:2] == ("prop", "BUMPKIT_PG_brushed_metal")}
    assert {gen.identifier(name) for name in inputs} <= shown
    assert ("roughness" in shown) == (values.get("Shading", "PBR") == "PBR")  # PBR's own settings only there
    result = render.render(exact=False, samples=2, resolution=(16, 16))
    assert nonfinite_pixels(result.combined) == (0, 0) and result.rgb[result.alpha > 0.5].max() > 0.02


def test_classic_brushed_metal_follows_the_light_and_sps_em_needs_an_image(addon):
    plane = lit_plane()
    sun = next(o for o in bpy.data.objects if o.type == "LIGHT")
    material, _ = gen.apply([plane], "brushed_metal", {"Samples": "3", "Shading": "CLASSIC"}, light=sun)
    bpy.context.scene.frame_set(1)  # drivers evaluate on a frame change
    towards = np.array(_sps_node(material).inputs["Light Direction"].default_value)
    assert np.allclose(towards, -np.array((0.3, 0.4, -1.0)) / np.linalg.norm((0.3, 0.4, -1.0)), atol=1e-5)
    with pytest.raises(ValueError, match=r"Environment Image=None: Shading='SPS_EM' needs an environment image"):
        gen.apply([plane], "brushed_metal", {"Shading": "SPS_EM"})
    assert json.loads(_sps_node(material).node_tree["bumpkit_options"])["mode"] == "classic"  # unchanged
