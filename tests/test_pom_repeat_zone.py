# SPDX-License-Identifier: GPL-3.0-or-later
"""The linear search as a Repeat Zone (``pom.ensure(repeat_zone=True)``, Blender 5.0+): the image
of the unrolled stages in either engine (those are golden-tested against numpy and OSL in
test_pom_render.py), refused where shader trees have no zones, and unrolled when a file with
zones (the self-shadow's too) is opened there."""

import json

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import compat
from bumpkit.node_groups import pom
from bumpkit.addon.bench.build import node_figures
from bumpkit.node_groups.graph import REPEAT_ZONE_OPTION, ZONE_LOOPS_SIGNATURE, count_nodes

needs_zones = pytest.mark.skipif(not compat.shader_repeat_zones(), reason="shader Repeat Zones need Blender 5.0")

LIGHT = (0.6, 0.3, 0.75)
# every state the zone carries: h and f with the UV of the last stage (refinement none), the
# bracket width (halving spare stages), runs of stages between stops; shadow, normals, clamping
CASES = {
    "none8": dict(max_steps=8, refinement="none"),
    "halve16": dict(max_steps=16, refinement="pom", spare_stages="halve"),
    "secant24-shadow-normal-clamp": dict(max_steps=24, refinement="secant", refine_steps=3, shadow_steps=6,
                                         normal_scheme=4, clamp_uv=True),
    "stops16": dict(max_steps=16, refinement="secant", refine_steps=2, stops=(2, 5, 9)),
}
OUTPUTS = {"h": "Height", "nrm": "Normal", "sh": "Shadow", "al": "Alpha", "uv5": "UV 5"}


def tracer_planes(repeat_zone, cases=CASES, outputs=OUTPUTS, *, emitted="UV", light=LIGHT, view_deg=58.0):
    """Each of ``cases``' tracers (name → ``pom.ensure`` options) on its own plane, seen in
    perspective (at 58°, view angles of about 35° to 80°, so rays take many step counts and hit at
    many stages): its output ``emitted`` emitted, ``outputs`` (AOV → output) as AOVs, a missing
    output as the emitted one."""
    render.reset()
    height = pom.demo_height_group()
    for index, (name, options) in enumerate(cases.items()):
        plane = render.uv_plane(size=1.0, name=name, location=((index % 2) - 0.5, 0.5 - index // 2, 0.0))
        material, tree, emission = render.emission_material(name, obj=plane)
        group = pom.ensure(height, name=f"POM {name}", repeat_zone=repeat_zone, **options)
        node = pom.node(tree, group)
        node.inputs["Depth"].default_value = 0.08
        node.inputs["Min Steps"].default_value = 3
        if "Light Direction" in node.inputs:
            node.inputs["Light Direction"].default_value = light
        tree.links.new(node.outputs[emitted], emission.inputs["Color"])
        for aov, output in outputs.items():
            render.aov_output(tree, node.outputs[output if output in node.outputs else emitted], aov)
    render.camera_perspective(view_deg, distance=2.9, fov_deg=40.0)


def render_tracers(engine, repeat_zone, outputs=OUTPUTS, **scene):
    """:func:`tracer_planes` rendered at 96 × 48: {"emitted": the image, AOV: its pass}."""
    tracer_planes(repeat_zone, outputs=outputs, **scene)
    aovs = {aov: "VALUE" if output.split()[0] in ("Height", "Shadow", "Alpha") else "COLOR"
            for aov, output in outputs.items()}
    result = render.render(aovs=aovs, engine=engine, resolution=(96, 48))
    return {"emitted": result.combined, **result.aovs}


def assert_same_images(zoned, unrolled):
    """Every image of ``zoned`` finite and bit for bit that of ``unrolled``."""
    for name in unrolled:
        assert np.isfinite(zoned[name]).all(), name
        off = zoned[name] != unrolled[name]
        assert not off.any(), f"{name}: {np.abs(zoned[name] - unrolled[name]).max()} off at {off.sum()} values"


@needs_zones
def test_zone_renders_the_unrolled_image(engine):
    """Every output of every case, bit for bit: Cycles unrolls the zone into the unrolled stages'
    nodes; EEVEE compiles a loop of the same operations."""
    unrolled = render_tracers(engine, False)
    zoned = render_tracers(engine, True)
    covered = unrolled["emitted"][..., 3] > 0
    assert covered.mean() > 0.5
    assert_same_images(zoned, unrolled)


@needs_zones
def test_zone_group_holds_one_stage_per_run_of_stages():
    """One zone per run of stages between stops, Max Steps iterations in all, one call of the
    stage group in each; fewer nodes stored than the unrolled group's, the same compiled (two zone
    nodes more per run)."""
    height = pom.demo_height_group()
    options = dict(max_steps=64, refinement="secant", refine_steps=3, stops=(8, 20))
    zoned = pom.ensure(height, name="zoned", repeat_zone=True, **options)
    unrolled = pom.ensure(height, name="unrolled", **options)
    starts = [n for n in zoned.nodes if n.bl_idname == "GeometryNodeRepeatInput"]
    assert sorted(n.inputs["Iterations"].default_value for n in starts) == [8, 12, 44]
    for start in starts:
        (stage,) = {link.to_node for socket in start.outputs for link in socket.links}
        assert stage.node_tree.name.startswith(pom.STAGE_GROUP_NAME)
    assert not any(n.bl_idname == "GeometryNodeRepeatInput" for n in unrolled.nodes)
    (zoned_compiled, zoned_stored), (unrolled_compiled, unrolled_stored) = \
        (node_figures(tree, skip={height.name}) for tree in (zoned, unrolled))
    assert zoned_stored < unrolled_stored
    assert zoned_compiled == unrolled_compiled + 2 * len(starts)
    assert pom.ensure(height, name="zoned", repeat_zone=True, **options) == zoned  # reused
    assert pom.ensure(height, name="zoned", **options).get("bumpkit_options") == unrolled.get("bumpkit_options")


def test_zone_refused_where_shader_trees_have_none():
    """Before 5.0 a Repeat Zone search is refused with one line and builds nothing; from 5.0 the
    cone search refuses it (its stages are not zoned)."""
    before = set(bpy.data.node_groups.keys())
    if compat.shader_repeat_zones():
        assert bpy.app.version >= (5, 0, 0)
        with pytest.raises(ValueError, match=r"^repeat_zone=True with search='cone': allowed only with search"):
            pom.check_repeat_zone(True, "cone")
    else:
        refusal = r"^repeat_zone=True: allowed from Blender 5\.0 \(this is 4\.\d+\.\d+\); shader node trees before"
        with pytest.raises(ValueError, match=refusal):
            pom.ensure(max_steps=16, repeat_zone=True)
        assert set(bpy.data.node_groups.keys()) <= before | {"Bumpkit Demo Height"}
    with pytest.raises(ValueError, match=r"^repeat_zone='yes': allowed are True and False$"):
        pom.check_repeat_zone("yes")


def test_sidebar_parallax_zones_its_linear_search_where_blender_has_zones(addon):
    """The Parallax material's tracer: its runs of stages are zones of Max Steps iterations in all
    from 5.0, and there are none before."""
    from bumpkit.addon import generators as gen

    plane = render.uv_plane(size=2.0)
    material, problems = gen.apply([plane], "parallax", {"Max Steps": 24}, backend="NODES")
    assert problems == []
    group = bpy.data.node_groups[f"Bumpkit POM ({material.name})"]
    starts = [n for n in group.nodes if n.bl_idname == "GeometryNodeRepeatInput"]
    assert sum(n.inputs["Iterations"].default_value for n in starts) == (24 if compat.shader_repeat_zones() else 0)


def _parallax(plane, values=None):
    """The sidebar's Parallax material at its defaults (and ``values``) on ``plane``; its tracer."""
    from bumpkit.addon import generators as gen

    material, problems = gen.apply([plane], "parallax", values or {}, backend="NODES")
    assert problems == []
    return bpy.data.node_groups[f"Bumpkit POM ({material.name})"]


def _parallax_scene(values=None):
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    render.sun((0.6, -0.5, -0.4) if values else (0.3, -0.4, -1.0), strength=3.0)  # low: long shadows
    return _parallax(render.uv_plane(size=2.0, name="Plane"), values)


def _zone_nodes(prefix=""):
    """The zone nodes of the groups whose name starts with ``prefix``."""
    return [n for g in bpy.data.node_groups if g.name.startswith(prefix)
            for n in g.nodes if n.bl_idname.startswith("GeometryNodeRepeat")]


SHADOW_GROUP = f"{pom.GROUP_NAME} Shadow "  # the groups of the self-shadow (pom._self_shadow)


@needs_zones
@pytest.mark.parametrize("dots", [False, True], ids=["separate xyz", "dot products"])
@pytest.mark.parametrize("values", [None, {"Shadows": True, "Max Steps": 16}], ids=["defaults", "shadows"])
def test_zones_of_a_saved_file_are_unrolled_on_load_where_shader_trees_have_none(addon, tmp_path, monkeypatch, dots,
                                                                                  values):
    """A Parallax material saved with zones (with Shadows, the self-shadow samples' zone too),
    opened where shader trees have none (4.5 opens such a file and renders another image, without
    a word; there Cycles also needs the dot products): the load unrolls each zone into the groups
    built there, so the image is the unrolled build's bit for bit and the next build reuses every
    group as loaded."""
    monkeypatch.setattr(compat, "shader_repeat_zones", lambda: False)  # as Blender before 5.0 builds
    monkeypatch.setattr(compat, "separate_xyz_holds_unread_outputs", lambda: dots)
    unrolled_counts = count_nodes(_parallax_scene(values))
    unrolled_image = render.render(resolution=(16, 16), samples=1).combined
    monkeypatch.setattr(compat, "shader_repeat_zones", lambda: True)  # as this Blender builds
    monkeypatch.setattr(compat, "separate_xyz_holds_unread_outputs", lambda: False)
    render.reset()
    _parallax_scene(values)
    assert _zone_nodes() and bool(_zone_nodes(SHADOW_GROUP)) == bool(values)
    path = tmp_path / "zones.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))

    monkeypatch.setattr(compat, "shader_repeat_zones", lambda: False)  # as Blender before 5.0 loads
    monkeypatch.setattr(compat, "separate_xyz_holds_unread_outputs", lambda: dots)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert not _zone_nodes()
    (tracer,) = [g for g in bpy.data.node_groups if g.name.startswith("Bumpkit POM (")]
    assert count_nodes(tracer) == unrolled_counts
    assert REPEAT_ZONE_OPTION not in json.loads(tracer["bumpkit_options"])
    shadows = [json.loads(g["bumpkit_options"]) for g in bpy.data.node_groups if g.name.startswith(SHADOW_GROUP)]
    assert bool(shadows) == bool(values) and not any(ZONE_LOOPS_SIGNATURE in options for options in shadows)
    stages = [json.loads(g["bumpkit_options"]) for g in bpy.data.node_groups if g.name.startswith(pom.STAGE_GROUP_NAME)]
    repeats = [options for options in stages if "step" in options]  # the groups of 2, 4 … stages
    assert repeats and all(r["step_options"] == bpy.data.node_groups[r["step"]]["bumpkit_options"] for r in repeats)
    pointers = {g.name: g.as_pointer() for g in bpy.data.node_groups}
    assert _parallax(bpy.data.objects["Plane"], values) == tracer  # the same options: every group reused as loaded
    assert {g.name: g.as_pointer() for g in bpy.data.node_groups} == pointers
    image = render.render(resolution=(16, 16), samples=1).combined
    assert image[..., :3].max() > 0.2
    assert np.array_equal(image, unrolled_image)
