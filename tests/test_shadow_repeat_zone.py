# SPDX-License-Identifier: GPL-3.0-or-later
"""The self-shadow samples as a Repeat Zone (``pom.zone_shadows``, with ``repeat_zone`` from
Blender 5.0): the image of the unrolled samples in either engine, the brick wall's tracers zoned
where the sidebar builds them, and the zones of a saved file unrolled on load where shader trees
have none; before 5.0 the samples are the repeated groups of the same counting step, and no
tracer builds a zone."""

import json

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import compat
from bumpkit.addon.bench.build import node_figures
from bumpkit.node_groups import pom
from bumpkit.node_groups.graph import REPEAT_ZONE_OPTION, ZONE_ITERATIONS, count_nodes

needs_zones = pytest.mark.skipif(not compat.shader_repeat_zones(), reason="shader Repeat Zones need Blender 5.0")

LIGHT = (0.8, -0.35, 0.45)  # low: long shadows, so far samples decide many pixels
# the most samples, two (a zone of one iteration), the shadows of each stop (the hit group), clamped
CASES = {
    "shadow64-clamp": dict(max_steps=8, refinement="none", shadow_steps=64, clamp_uv=True),
    "shadow2": dict(max_steps=12, refinement="pom", shadow_steps=2),
    "stops-shadow16": dict(max_steps=16, refinement="secant", refine_steps=2, stops=(3, 7), shadow_steps=16),
    "shadow9-scene": dict(max_steps=12, refinement="pom", shadow_steps=9, depth_units="SCENE"),
}
OUTPUTS = {"sh": "Shadow", "sh3": "Shadow 3", "sh7": "Shadow 7"}


def _zones(groups=None):
    """The Repeat Input nodes of ``groups`` (default: every node group)."""
    groups = bpy.data.node_groups if groups is None else groups
    return [n for g in groups for n in g.nodes if n.bl_idname == "GeometryNodeRepeatInput"]


def _scene(repeat_zone):
    """Each case's tracer on its own plane, seen in perspective: its shadow emitted (the other
    outputs as AOVs: the shadow of stops 3 and 7, where there are stops)."""
    render.reset()
    height = pom.demo_height_group()
    for index, (name, options) in enumerate(CASES.items()):
        plane = render.uv_plane(size=1.0, name=name, location=((index % 2) - 0.5, 0.5 - index // 2, 0.0))
        material, tree, emission = render.emission_material(name, obj=plane)
        group = pom.ensure(height, name=f"POM {name}", repeat_zone=repeat_zone, **options)
        node = pom.node(tree, group)
        node.inputs["Depth"].default_value = 0.08
        node.inputs["Min Steps"].default_value = 3
        node.inputs["Light Direction"].default_value = LIGHT
        tree.links.new(node.outputs["Shadow"], emission.inputs["Color"])
        for aov, output in OUTPUTS.items():
            render.aov_output(tree, node.outputs[output if output in node.outputs else "Shadow"], aov)
    render.camera_perspective(50.0, distance=2.9, fov_deg=40.0)


def _render(engine, repeat_zone):
    _scene(repeat_zone)
    result = render.render(aovs={aov: "VALUE" for aov in OUTPUTS}, engine=engine, resolution=(96, 48))
    return {"shadow": result.combined, **result.aovs}


@needs_zones
def test_zone_shadows_render_the_unrolled_image(engine):
    """Every shadow output of every case, bit for bit: the zone's sample j computes the fraction
    j/S and the weight (S - j + 1)/S as the unrolled samples do."""
    unrolled = _render(engine, False)
    assert not _zones()
    zoned = _render(engine, True)
    assert len({n.id_data.name for n in _zones()} - {f"POM {name}" for name in CASES}) >= len(CASES) - 1
    shadow = unrolled["shadow"][..., 0][unrolled["shadow"][..., 3] > 0]
    assert shadow.size > 0.5 * unrolled["shadow"][..., 0].size
    assert (shadow < 0.5).mean() > 0.1 and (shadow > 0.9).mean() > 0.1, "the relief casts shadows at this light"
    for name in unrolled:
        assert np.isfinite(zoned[name]).all(), name
        off = zoned[name] != unrolled[name]
        assert not off.any(), f"{name}: {np.abs(zoned[name] - unrolled[name]).max()} off at {off.sum()} values"


def _shadow_group(tracer):
    (group,) = {n.node_tree for n in tracer.nodes if n.bl_idname == "ShaderNodeGroup"
                and n.node_tree.name.startswith(f"{pom.GROUP_NAME} Shadow ")}
    return group


def test_shadow_samples_are_one_zone_where_blender_has_zones_else_repeated_groups():
    """64 samples: the first, then the counting sample step in one zone of 63 iterations (the
    same nodes compiled but the zone's two, fewer stored); unrolled (before 5.0 always) the
    step's groups of 32, 16 … 1 samples, one group node each, so a rebuild stays short."""
    height = pom.demo_height_group()
    options = dict(max_steps=16, refinement="pom", shadow_steps=64)
    unrolled = pom.ensure(height, name="unrolled", **options)
    assert not _zones()
    called = [n.node_tree.name for n in _shadow_group(unrolled).nodes if n.bl_idname == "ShaderNodeGroup"]
    repeats = [name for name in called if name != height.name]  # the first sample reads the height itself
    (step_name,) = {name.split(" ×")[0] for name in repeats}
    assert step_name.startswith(pom.SHADOW_SAMPLE_GROUP_NAME)
    assert sorted(int(name.split(" ×")[1]) if " ×" in name else 1 for name in repeats) == [1, 2, 4, 8, 16, 32]
    if not compat.shader_repeat_zones():
        assert not pom.use_repeat_zone()
        return
    zoned = pom.ensure(height, name="zoned", repeat_zone=True, **options)
    shadow = _shadow_group(zoned)
    (start,) = _zones([shadow])
    assert start.inputs["Iterations"].default_value == 63
    (step,) = [n for n in shadow.nodes if n.get(ZONE_ITERATIONS) is not None]
    assert step.node_tree.name == step_name  # one step group for both builds
    (zoned_compiled, zoned_stored), (unrolled_compiled, unrolled_stored) = \
        (node_figures(tree, skip={height.name}) for tree in (zoned, unrolled))
    assert zoned_compiled == unrolled_compiled + 2 + 2  # the search's zone and the shadows' zone
    assert zoned_stored < unrolled_stored


def _brick_tracer(values):
    from bumpkit.addon import generators as gen

    material, problems = gen.apply([render.uv_plane(size=2.0, name="Wall")], "brick_wall", values, backend="NODES")
    assert problems == []
    return bpy.data.node_groups[f"{material.name} Tracing"]


@pytest.mark.parametrize("values", [{"Tracing": "STEPS", "Max Steps": 24, "Shadow Steps": 12},
                                    {"Tracing": "EXACT", "Shadow Steps": 6}], ids=["steps", "exact"])
def test_sidebar_brick_wall_zones_its_search_and_shadows_where_blender_has_zones(addon, values):
    """The brick wall's step tracer: its runs of stages (Max Steps iterations in all) and the
    shadow samples after the first are zones from 5.0, the exact tracer's shadow samples too;
    before 5.0 nothing is a zone and the tracer is the unrolled one."""
    tracer = _brick_tracer(values)
    zones = _zones([tracer, *(n.node_tree for n in tracer.nodes if n.bl_idname == "ShaderNodeGroup")])
    shadow_zones = [n for n in _zones() if n.id_data.name.startswith(f"{pom.GROUP_NAME} Shadow ")]
    options = json.loads(tracer["bumpkit_options"])
    if not compat.shader_repeat_zones():
        assert not _zones() and REPEAT_ZONE_OPTION not in options
        return
    assert options[REPEAT_ZONE_OPTION] is True
    shadow_steps = values["Shadow Steps"]
    assert {n.inputs["Iterations"].default_value for n in shadow_zones} == {shadow_steps - 1}
    if values["Tracing"] == "STEPS":
        searched = [n for n in zones if n not in shadow_zones and n.id_data == tracer]
        assert sum(n.inputs["Iterations"].default_value for n in searched) == values["Max Steps"]


def _parallax(plane):
    from bumpkit.addon import generators as gen

    material, problems = gen.apply([plane], "parallax", {"Shadows": True, "Max Steps": 16}, backend="NODES")
    assert problems == []
    return bpy.data.node_groups[f"Bumpkit POM ({material.name})"]


def _parallax_scene():
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    render.sun((0.6, -0.5, -0.4), strength=3.0)
    return _parallax(render.uv_plane(size=2.0, name="Plane"))


@needs_zones
def test_shadow_zones_of_a_saved_file_are_unrolled_on_load_where_shader_trees_have_none(addon, tmp_path, monkeypatch):
    """A Parallax material with Shadows saved with zones, opened as Blender before 5.0 opens it:
    the load unrolls the shadow samples' zone as well as the search's, into the groups built
    there, so the image is the unrolled build's bit for bit and the next build reuses them."""
    monkeypatch.setattr(compat, "shader_repeat_zones", lambda: False)  # as Blender before 5.0 builds
    unrolled_counts = count_nodes(_parallax_scene())
    unrolled_image = render.render(resolution=(16, 16), samples=1).combined
    monkeypatch.setattr(compat, "shader_repeat_zones", lambda: True)  # as this Blender builds
    render.reset()
    _parallax_scene()
    assert [n for n in _zones() if n.id_data.name.startswith(f"{pom.GROUP_NAME} Shadow ")]
    path = tmp_path / "shadow zones.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))

    monkeypatch.setattr(compat, "shader_repeat_zones", lambda: False)  # as Blender before 5.0 loads
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert not _zones()
    (tracer,) = [g for g in bpy.data.node_groups if g.name.startswith("Bumpkit POM (")]
    assert count_nodes(tracer) == unrolled_counts
    for group in bpy.data.node_groups:
        options = json.loads(group.get("bumpkit_options", "{}"))
        if group.name.startswith(f"{pom.GROUP_NAME} Shadow "):
            assert "zone_loops" not in options and REPEAT_ZONE_OPTION not in options
    pointers = {g.name: g.as_pointer() for g in bpy.data.node_groups}
    assert _parallax(bpy.data.objects["Plane"]) == tracer  # the same options: every group reused as loaded
    assert {g.name: g.as_pointer() for g in bpy.data.node_groups} == pointers
    image = render.render(resolution=(16, 16), samples=1).combined
    assert image[..., :3].max() > 0.2
    assert np.array_equal(image, unrolled_image)
