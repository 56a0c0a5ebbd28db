# SPDX-License-Identifier: GPL-3.0-or-later
"""The node-graph helper: operators emit the right nodes and compute the right values."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.compat import new_material, separate_xyz_holds_unread_outputs
from bumpkit.node_groups.graph import Graph, Param, add_param, add_socket, called_groups, count_nodes, ensure_group


def build_demo(tree, steps=3):
    add_socket(tree, "UV", "INPUT", "NodeSocketVector")
    add_param(tree, Param("Gain", 2.0, 0.0, 10.0, unit="×", description="multiplier"))
    add_socket(tree, "Out", "OUTPUT", "NodeSocketVector")
    add_socket(tree, "Sum", "OUTPUT", "NodeSocketFloat")
    g = Graph(tree)
    uv, gain = g.input("UV"), g.input("Gain")
    total = uv.x * 0.0
    for i in range(steps):  # an unrolled loop is a Python loop
        total = total + uv.x * gain - i
    g.output("Out", g.combine(uv.x * uv.x, 1.0 - uv.y, gain / 4.0))
    g.output("Sum", total)


def render_group(group, color, value=None):
    """An 8 × 8 render of a plane whose emission is output ``color`` of ``group`` fed the UV,
    with output ``value`` in the AOV "sum"; other objects are removed first, groups stay."""
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    plane = render.uv_plane(size=2.0)
    _, tree, emission = render.emission_material(obj=plane)
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], node.inputs["UV"])
    tree.links.new(node.outputs[color], emission.inputs["Color"])
    if value is not None:
        render.aov_output(tree, node.outputs[value], "sum")
    render.camera_ortho(scale=2.0)
    return render.render(aovs={"sum": "VALUE"} if value is not None else None, resolution=(8, 8))


def test_operators_and_values_in_a_render():
    group = ensure_group("Demo", {"steps": 3}, build_demo)
    result = render_group(group, "Out", "Sum")
    u = (np.arange(8) + 0.5) / 8
    v = ((np.arange(8) + 0.5) / 8)[::-1]
    assert np.allclose(result.combined[..., 0], (u * u)[None, :], atol=1e-6)
    assert np.allclose(result.combined[..., 1], (1 - v)[:, None], atol=1e-6)
    assert np.allclose(result.combined[..., 2], 0.5, atol=1e-6)
    assert np.allclose(result.aovs["sum"], (3 * 2 * u - 3)[None, :], atol=1e-5)


def test_node_counts_grow_with_the_loop_and_separate_is_shared():
    small = count_nodes(ensure_group("Demo3", {"steps": 3}, build_demo))
    large = count_nodes(ensure_group("Demo6", {"steps": 6}, lambda t: build_demo(t, 6)))
    assert large["ShaderNodeMath"] - small["ShaderNodeMath"] == 3 * 3  # multiply, add, subtract per step
    if separate_xyz_holds_unread_outputs():  # one dot product per component read: x and y
        assert "ShaderNodeSeparateXYZ" not in small and small["ShaderNodeVectorMath"] == 2
    else:
        assert small["ShaderNodeSeparateXYZ"] == 1


def test_same_options_reuse_changed_options_rebuild_in_place():
    first = ensure_group("Demo", {"steps": 3}, build_demo)
    material = new_material("User")
    material.node_tree.nodes.new("ShaderNodeGroup").node_tree = first
    assert ensure_group("Demo", {"steps": 3}, build_demo) == first
    rebuilt = ensure_group("Demo", {"steps": 5}, lambda t: build_demo(t, 5))
    assert rebuilt.name == "Demo" and len(bpy.data.node_groups) == 1
    user = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    assert user.node_tree == rebuilt


def test_failed_build_leaves_the_old_group():
    first = ensure_group("Demo", {"steps": 3}, build_demo)

    def broken(tree):
        Graph(tree).input("missing")

    with pytest.raises(KeyError):
        ensure_group("Demo", {"steps": 4}, broken)
    assert list(bpy.data.node_groups) == [first] and first.get("bumpkit_options")


def test_param_check_names_the_parameter():
    steps = Param("Steps", 16, 1, 128, unit="steps")
    assert steps.check(8) == 8
    with pytest.raises(ValueError, match=r"Steps=0: allowed is 1 to 128 steps"):
        steps.check(0)


# loops and calls built as groups -------------------------------------------------------------
def loop_step(g, state, shared):
    """A step whose result depends on the order of the steps, and an extra output."""
    total = state["total"] * shared["decay"] + g.sqrt(state["total"] + shared["u"])
    return {"total": total, "point": g.vmath("MULTIPLY_ADD", shared["uv"], total, (0.0, 0.0, 1.0))}


def build_loop(tree, steps, *, grouped):
    add_socket(tree, "UV", "INPUT", "NodeSocketVector")
    add_socket(tree, "Sum", "OUTPUT", "NodeSocketFloat")
    add_socket(tree, "Point", "OUTPUT", "NodeSocketVector")
    g = Graph(tree)
    uv = g.input("UV")
    state, shared = {"total": uv.x}, {"u": uv.y, "decay": g.value(0.5), "uv": uv}
    if grouped:
        state = g.repeat(steps, "Loop", {"body": "loop_step"}, loop_step, state, shared)
    else:
        for _ in range(steps):
            state = loop_step(g, state, shared)
    g.output("Sum", state["total"])
    g.output("Point", state["point"])


@pytest.mark.parametrize("steps", [5, 13])
def test_a_repeated_loop_renders_and_counts_as_the_flat_one(steps):
    flat = ensure_group("Flat", {"steps": steps}, lambda t: build_loop(t, steps, grouped=False))
    grouped = ensure_group("Grouped", {"steps": steps}, lambda t: build_loop(t, steps, grouped=True))
    for recursive in (True, False):
        assert count_nodes(grouped, recursive=recursive) == count_nodes(flat, recursive=recursive)
    # 13 = 8 + 4 + 1: three group nodes in the caller, groups of 1, 2, 4 and 8 steps
    assert sum(n.bl_idname == "ShaderNodeGroup" for n in grouped.nodes) == bin(steps).count("1")
    flat_result, grouped_result = render_group(flat, "Point", "Sum"), render_group(grouped, "Point", "Sum")
    assert np.array_equal(grouped_result.combined, flat_result.combined)
    assert np.array_equal(grouped_result.aovs["sum"], flat_result.aovs["sum"])
    u = (np.arange(8) + 0.5) / 8
    total = u.copy()
    for _ in range(steps):
        total = total * 0.5 + np.sqrt(total + ((np.arange(8) + 0.5) / 8)[::-1, None])
    assert np.allclose(grouped_result.aovs["sum"], total, rtol=1e-5)


def test_a_long_loop_stores_few_nodes_and_reuses_its_groups():
    group = ensure_group("Long", {"steps": 200}, lambda t: build_loop(t, 200, grouped=True))
    stored = sum(len(g.nodes) for g in bpy.data.node_groups)
    assert count_nodes(group)["ShaderNodeMath"] == 200 * 4 and stored < 60
    names = {g.name for g in bpy.data.node_groups}
    ensure_group("Long", {"steps": 100}, lambda t: build_loop(t, 100, grouped=True))  # 64 + 32 + 4: reused
    assert {g.name for g in bpy.data.node_groups} == names


def test_calls_with_other_constants_share_one_group():
    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        add_socket(tree, "Out", "OUTPUT", "NodeSocketVector")
        g = Graph(tree)
        x = g.input("UV").x

        def affine(sg, v):
            return {"y": v["x"] * v["k"] + v["c"]}

        parts = [g.call("Affine", {}, affine, {"x": x, "k": float(k), "c": 1.0})["y"] for k in (1, 2, 3)]
        g.output("Out", g.combine(*parts))

    group = ensure_group("Calls", {}, build)
    calls = [n.node_tree for n in group.nodes if n.bl_idname == "ShaderNodeGroup"]
    assert len(calls) == 3 and len(set(calls)) == 1 and count_nodes(group)["ShaderNodeMath"] == 3 * 2
    assert not called_groups(group)  # the called group is part of this one
    color = render_group(group, "Out").combined[0, :, :3]
    u = (np.arange(8) + 0.5) / 8
    assert np.allclose(color, np.stack([u + 1, 2 * u + 1, 3 * u + 1], -1), atol=1e-6)
