# SPDX-License-Identifier: GPL-3.0-or-later
"""An SPS group applied as a material's surface, and its light direction driven by a light."""

import bpy

from ...addon import compat
from .builder import GROUP_NAME, ensure, node
from .options import PARAMS, PRESET_VALUES, PRESETS, _choice, check_options


def check_object(obj, uv_map=""):
    """Refuse an object without the UV map SPS needs (its tangent defines the brush frame)."""
    data = getattr(obj, "data", None)
    layers = getattr(data, "uv_layers", None)
    if layers is None or len(layers) == 0:
        raise ValueError(f"object {obj.name!r}: has no UV map; SPS needs UVs for its brush "
                         "direction (without them the group shades with the plain normal)")
    if uv_map and uv_map not in layers:
        raise ValueError(f"uv_map={uv_map!r}: object {obj.name!r} has only {', '.join(l.name for l in layers)}")


def build_material(material, options=None, *, preset="brushed", values=None, group_name=None, **overrides):
    """Fill ``material``'s node tree with the SPS group as its surface; returns the group node.

    ``preset``: ``brushed`` or ``particles`` (micro-particle paint: random directions per
    cell). ``values`` sets group inputs by name. With ``mask='sine'`` the Time input is driven
    by ``frame / fps``, so the mask moves with the frame (Listing 11).
    """
    _choice("preset", preset, tuple(PRESETS))
    merged = dict(PRESETS[preset])
    merged.update(options or {})
    merged.update(overrides)
    opts = check_options(merged)
    inputs = {**PRESET_VALUES[preset], **(values or {})}
    for key, value in inputs.items():
        if key in PARAMS and not hasattr(value, "__len__"):
            PARAMS[key].check(value)
    group = ensure(opts, name=group_name or f"{GROUP_NAME} {material.name}")
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    sps_node = node(tree, group, **inputs)
    sps_node.location = (-250.0, 0.0)
    tree.links.new(sps_node.outputs["Shader"], output.inputs["Surface"])
    if opts["mask"] == "sine":
        curve = sps_node.inputs["Time"].driver_add("default_value")
        fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
        curve.driver.expression = f"frame / {fps!r}"
    return sps_node


def apply_material(obj, options=None, *, name="SPS", preset="brushed", values=None, **overrides):
    """A new material ``name`` on ``obj`` whose surface is the SPS group; returns (material, group node).

    See :func:`build_material` for ``preset`` and ``values``; ``obj`` must have the UV map.
    """
    merged = {**(options or {}), **overrides}
    check_object(obj, check_options({**PRESETS.get(preset, {}), **merged})["uv_map"])
    material = compat.new_material(name)
    node = build_material(material, merged, preset=preset, values=values, group_name=f"{GROUP_NAME} {name}")
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return material, node


def drive_light_direction(node, light):
    """Drive the group's Light Direction (classic mode) from a light object: the unit direction
    towards it (see :func:`bumpkit.node_groups.lights.drive_light_direction`)."""
    from ..lights import drive_light_direction as drive

    if "Light Direction" not in node.inputs:
        raise ValueError(f"node {node.name!r}: has no Light Direction input (use mode='classic')")
    drive(node.inputs["Light Direction"], light)
