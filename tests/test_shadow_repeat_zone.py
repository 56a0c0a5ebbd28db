# SPDX-License-Identifier: GPL-3.0-or-later
"""The self-shadow samples as a Repeat Zone (``pom.zone_shadows``, with ``repeat_zone`` from
Blender 5.0): the image of the unrolled samples in either engine, and the brick wall's tracers
zoned where the sidebar builds them (test_pom_repeat_zone.py unrolls them when a saved file is
opened where shader trees have none); before 5.0 the samples are the repeated groups of the same
counting step, and no tracer builds a zone."""

import json

import bpy
import pytest
from test_pom_repeat_zone import SHADOW_GROUP, assert_same_images, needs_zones, render_tracers

from bumpkit import render
from bumpkit.addon import compat
from bumpkit.addon.bench.build import node_figures
from bumpkit.node_groups import pom
from bumpkit.node_groups.graph import REPEAT_ZONE_OPTION, ZONE_ITERATIONS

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


@needs_zones
def test_zone_shadows_render_the_unrolled_image(engine):
    """Every shadow output of every case, bit for bit: the zone's sample j computes the fraction
    j/S and the weight (S - j + 1)/S as the unrolled samples do."""
    scene = dict(cases=CASES, outputs=OUTPUTS, emitted="Shadow", light=LIGHT, view_deg=50.0)
    unrolled = render_tracers(engine, False, **scene)
    assert not _zones()
    zoned = render_tracers(engine, True, **scene)
    iterations = [n.inputs["Iterations"].default_value for n in _zones() if n.id_data.name.startswith(SHADOW_GROUP)]
    assert sorted(iterations) == sorted(case["shadow_steps"] - 1 for case in CASES.values())
    shadow = unrolled["emitted"][..., 0][unrolled["emitted"][..., 3] > 0]
    assert shadow.size > 0.5 * unrolled["emitted"][..., 0].size
    assert (shadow < 0.5).mean() > 0.1 and (shadow > 0.9).mean() > 0.1, "the relief casts shadows at this light"
    assert_same_images(zoned, unrolled)


def _shadow_group(tracer):
    (group,) = {n.node_tree for n in tracer.nodes if n.bl_idname == "ShaderNodeGroup"
                and n.node_tree.name.startswith(SHADOW_GROUP)}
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
    shadow_zones = [n for n in _zones() if n.id_data.name.startswith(SHADOW_GROUP)]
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
