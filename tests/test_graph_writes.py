# SPDX-License-Identifier: GPL-3.0-or-later
"""The batched writes of a group build (locations in one write at the end, constant inputs one
node at a time, no property write that changes nothing) build the same trees as writing each
value at once, and the groups open laid out left to right."""

import bpy
import pytest

from bumpkit.addon import compat
from bumpkit.node_groups import graph, pom
from bumpkit.node_groups.brick_wall import brick_wall_material


def _plain(value):
    """A comparable form of an RNA value: IDs by name, arrays as lists, floats rounded."""
    if isinstance(value, bpy.types.ID):
        return ("ID", value.name)
    if isinstance(value, bpy.types.bpy_struct):
        return ("struct", type(value).__name__)
    if hasattr(value, "__len__") and not isinstance(value, str):
        return [_plain(item) for item in value]
    return round(value, 6) if isinstance(value, float) else value


def _sockets(sockets):
    return [(s.identifier, s.name, s.type, s.is_linked, s.enabled, s.hide,
             _plain(s.default_value) if hasattr(s, "default_value") else None) for s in sockets]


def _node(node):
    properties = {}
    for prop in node.bl_rna.properties:
        if prop.identifier != "rna_type" and prop.type != "COLLECTION":
            properties[prop.identifier] = _plain(getattr(node, prop.identifier))
    return {"properties": properties, "inputs": _sockets(node.inputs), "outputs": _sockets(node.outputs),
            "custom": {key: _plain(node[key]) for key in node.keys()}}


def signature(tree, trees=None):
    """{tree name: interface, nodes (every RNA property, location included, and every socket's
    value), links and custom properties} of ``tree`` and of every group it uses."""
    trees = {} if trees is None else trees
    if tree.name in trees:
        return trees
    interface = [{key: _plain(getattr(item, key)) for key in ("item_type", "name", "in_out", "socket_type",
                                                                "default_value", "min_value", "max_value",
                                                                "description") if hasattr(item, key)}
                 for item in tree.interface.items_tree]
    trees[tree.name] = {
        "interface": interface, "nodes": [_node(node) for node in tree.nodes],
        "links": [(link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier)
                  for link in tree.links],
        "custom": {key: _plain(tree[key]) for key in tree.keys()}}
    for node in tree.nodes:
        if node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None:
            signature(node.node_tree, trees)
    return trees


def _brick_wall():
    """The exact brick tracer with self-shadows and its stops: calls, repeats, constants."""
    return brick_wall_material("Wall", tracing="exact", self_shadow=True, shadow_steps=6).node_tree


def _pom_group():
    """Secant POM with normals, shadows and stops; the linear search in a Repeat Zone where
    Blender has them (an Iterations input that takes whole numbers)."""
    return pom.ensure(max_steps=16, refinement="secant", shadow_steps=4, normal_scheme=4, stops=(4, 8),
                      repeat_zone=compat.shader_repeat_zones())


def _built(build, batched, monkeypatch):
    monkeypatch.setattr(graph, "batch_writes", batched)
    for group in list(bpy.data.node_groups):
        bpy.data.node_groups.remove(group)
    for material in list(bpy.data.materials):
        bpy.data.materials.remove(material)
    return signature(build())


@pytest.mark.parametrize("build", [_brick_wall, _pom_group], ids=["brick wall", "pom group"])
def test_batched_writes_build_the_trees_that_writing_each_value_at_once_builds(build, monkeypatch):
    reference = _built(build, False, monkeypatch)
    batched = _built(build, True, monkeypatch)
    assert batched.keys() == reference.keys()
    for name in reference:
        assert batched[name] == reference[name], name
    # the comparison covers what the batching writes: locations, constants and properties
    nodes = [node for tree in reference.values() for node in tree["nodes"]]
    assert sum(node["properties"]["location"] != [0.0, 0.0] for node in nodes) > len(nodes) / 2
    constants = [socket[-1] for node in nodes for socket in node["inputs"] if not socket[3] and socket[-1] not in
                 (None, 0.0, [0.0, 0.0, 0.0], 0.5)]
    assert len(constants) > 50
    assert {"MULTIPLY", "ADD", "DOT_PRODUCT"} <= {node["properties"].get("operation") for node in nodes}


def _laid_out_groups(tree, seen):
    for node in tree.nodes:
        inner = node.node_tree if node.bl_idname == "ShaderNodeGroup" else None
        if inner is not None and inner.name not in seen:
            seen[inner.name] = inner
            _laid_out_groups(inner, seen)
    return seen


@pytest.mark.parametrize("build", [_brick_wall, _pom_group], ids=["brick wall", "pom group"])
def test_groups_open_with_every_link_running_left_to_right(build):
    groups = _laid_out_groups(build(), {})
    assert len(groups) > 3
    for group in groups.values():
        for link in group.links:
            assert link.from_node.location.x < link.to_node.location.x, (group.name, link.from_node.name,
                                                                         link.to_node.name)
        output = next(node for node in group.nodes if node.bl_idname == "NodeGroupOutput")
        assert output.location.x == max(node.location.x for node in group.nodes)
        assert not any("bumpkit_column" in node for node in group.nodes)  # columns are not saved with the file
