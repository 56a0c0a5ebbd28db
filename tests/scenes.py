# SPDX-License-Identifier: GPL-3.0-or-later
"""Scenes the tests share, built from the render driver's blocks."""

from bumpkit import render


def plane_grid(names, *, columns=None, size=1.0, spacing=None, material=None, **camera):
    """One UV plane of side ``size`` (or (width, height)) per name, in rows of ``columns``
    (default: one row) ``spacing`` apart (default ``size``: touching) centred on the origin, the
    first row on top, and an orthographic camera (``camera``: its view, azimuth, distance) whose
    view spans the columns exactly (the scene's camera). Returns the planes; with ``material``,
    each plane uses it. Rendered at ``columns × n`` by ``rows × n`` pixels, each plane's cell is
    an n × n block, in reading order."""
    names = list(names)
    columns = columns or len(names)
    rows = -(-len(names) // columns)
    spacing = spacing or size
    planes = []
    for index, name in enumerate(names):
        column, row = index % columns, index // columns
        location = (spacing * (column - (columns - 1) / 2), spacing * ((rows - 1) / 2 - row), 0.0)
        plane = render.uv_plane(size=size, name=name, location=location)
        if material is not None:
            plane.data.materials.append(material)
        planes.append(plane)
    render.camera_ortho(scale=spacing * columns, **camera)
    return planes


def sunlit_wall(view_deg, azimuth_deg=30.0):
    """A 2 m UV plane under a sun in a near-black world, seen by an orthographic camera
    ``view_deg`` from its normal: the brick walls' early-out scenes. Returns the plane."""
    plane = render.uv_plane(2.0)
    render.sun((0.3, -0.4, -1.0))
    render.world_color((0.05, 0.05, 0.05))
    render.camera_ortho(2.0, view_deg=view_deg, azimuth_deg=azimuth_deg)
    return plane


def mirror_u(obj):
    """Mirror the "UVMap" of ``obj`` in u (u → 1 − u): a mirrored UV island, bitangent sign −1."""
    import numpy as np

    layer = obj.data.uv_layers["UVMap"]
    uv = np.zeros(len(layer.data) * 2, np.float32)
    layer.data.foreach_get("uv", uv)
    uv[0::2] = 1.0 - uv[0::2]
    layer.data.foreach_set("uv", uv)


def material_outputs(material):
    """{target: Material Output node} of ``material``: "ALL", or "CYCLES" and "EEVEE"."""
    return {n.target: n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"}


def early_out_self_shadow(build, tracer, steps, shadow_steps):
    """How an early-out test of ``tracer`` (``compat.EARLY_OUT_TRACERS``) with ``steps``
    stages runs on this Blender (``compat.cycles_early_out``): True, with ``shadow_steps``
    self-shadow samples; False, without (it builds the tree only so); None, not at all (no tree
    even without). Where the tree is not built with self-shadow, it first checks that
    ``build()`` (with self-shadow) makes the one Material Output of the one chain."""
    from bumpkit.addon import compat

    if compat.cycles_early_out(tracer, steps, shadow_steps):
        return True
    assert list(material_outputs(build())) == ["ALL"]
    return False if compat.cycles_early_out(tracer, steps, 0) else None
