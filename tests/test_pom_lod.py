# SPDX-License-Identifier: GPL-3.0-or-later
"""LOD by texel footprint: the node group (its LOD Pixel Size driven from the scene camera) and
the OSL script (Cycles' UV derivatives) rendered on a small copy of ``bench lod``'s ground
plane, each against its numpy mirror at the pixel centres; the fade spans the whole range in
one image (near rows traced, far rows the plain UV)."""

import math

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.bench import lod
from bumpkit.addon.core import pom as core
from bumpkit.addon.exr import write_exr
from bumpkit.node_groups import pom as builder
from bumpkit.node_groups.graph import count_nodes

RESOLUTION = (64, 32)
UV_TOL = 2e-4        # UV units (0.013 texels of the 64² relief)
TIE_SHARE = 0.005    # pixels allowed beyond it: search steps landing a hair above or below the surface


def _scene(tmp_path):
    path = str(tmp_path / "relief.exr")
    write_exr(path, {"Y": lod.relief()})
    plane, camera, height = lod.build_scene(path)
    render.configure(resolution=RESOLUTION)
    return plane, camera, height


def _assert_matches_mirror(name, rendered, rays, variant, values, backend, refinement="secant"):
    expected = lod.numpy_trace(rays, variant, values, backend=backend, refinement=refinement)
    ok = rays.covered & (np.abs(rays.point[:, :2]).max(-1) < lod.EXTENT / 2 - 0.1)
    assert np.isfinite(rendered[ok]).all(), name
    diff = np.abs(rendered[ok] - expected[ok]).max(-1)
    assert (diff > UV_TOL).mean() <= TIE_SHARE, f"{name}: {(diff > UV_TOL).sum()} pixels off, worst {diff.max():.3g}"
    return ok


def _values(camera, resolution):
    """The footprint LOD's sockets, fading between the 20th and the 60th percentile of the
    image's footprint, so that the image holds traced, fading and plain pixels."""
    rays = lod.Rays(camera, resolution)
    low, high = np.percentile(lod.node_footprint(rays)[rays.covered], [20, 60])
    values = lod.lod_values("footprint", camera, resolution)
    values.update({core.LOD_FOOTPRINT_START.name: float(low), core.LOD_FOOTPRINT_LENGTH.name: float(high - low)})
    return values


def _fade(rays, backend, values):
    texels = (lod.cycles_footprint(rays) if backend == "osl" else lod.node_footprint(rays))
    return core.lod_fade(texels, values[core.LOD_FOOTPRINT_START.name], values[core.LOD_FOOTPRINT_LENGTH.name])


def test_footprint_lod_builds_only_what_it_needs():
    height = builder.demo_height_group()
    depth = count_nodes(builder.ensure(height, name="d", max_steps=8, refinement="none", lod="depth"), recursive=False)
    footprint = builder.ensure(height, name="f", max_steps=8, refinement="none", lod="footprint")
    counts = count_nodes(footprint, recursive=False)
    assert counts["ShaderNodeCameraData"] == depth["ShaderNodeCameraData"] == 1
    assert counts["ShaderNodeVectorTransform"] == 2 and "ShaderNodeVectorTransform" not in depth  # a UV unit's length
    names = {s.name for s in footprint.interface.items_tree if s.in_out == "INPUT"}
    assert {"LOD Texels", "LOD Footprint Start", "LOD Footprint Length", "LOD Pixel Size", "Tile Size U"} <= names
    assert "LOD Start" not in names
    with pytest.raises(ValueError, match="lod='mip': allowed are off, depth, footprint, footprint steps"):
        builder.ensure(height, name="bad", lod="mip")
    assert "bad" not in bpy.data.node_groups


@pytest.mark.parametrize("variant", ["footprint", "footprint steps"])
def test_node_group_footprint_lod_matches_numpy_and_follows_the_camera(tmp_path, variant):
    plane, camera, height = _scene(tmp_path)
    values = _values(camera, RESOLUTION)
    # no refinement: the hit is the last linear step's, so the faded step count shows in the UV
    node = lod.node_material(plane, height, variant, values, refinement="none")
    fcurve = node.id_data.animation_data.drivers[0]
    assert fcurve.driver.is_valid and fcurve.driver.is_simple_expression  # runs without Python scripts allowed
    rays = lod.Rays(camera, RESOLUTION)
    fade = _fade(rays, "nodes", values)[rays.covered]
    assert fade.min() == 0 and fade.max() == 1 and ((fade > 0) & (fade < 1)).mean() > 0.1
    ok = _assert_matches_mirror("nodes", lod.render_uv(RESOLUTION), rays, variant, values, "nodes", "none")
    far = rays.covered & (_fade(rays, "nodes", values) == 1) & ok
    assert far.sum() > 100
    assert node.inputs[core.LOD_PIXEL_SIZE.name].default_value == pytest.approx(builder.pixel_size(camera, bpy.context.scene))

    # the user changes the lens and the render size: the driver follows, the fade moves
    node = lod.node_material(plane, height, variant, values)
    camera.data.angle = math.radians(25.0)
    resolution = (96, 48)
    render.configure(resolution=resolution)
    rays = lod.Rays(camera, resolution)
    _assert_matches_mirror("nodes after a lens change", lod.render_uv(resolution), rays, variant, values, "nodes")
    assert node.inputs[core.LOD_PIXEL_SIZE.name].default_value == pytest.approx(2 * math.tan(math.radians(12.5)) / 96)

    # another scene camera: the driver reads whichever is active
    other = bpy.data.objects.new("Other", bpy.data.cameras.new("Other"))
    other.data.angle = math.radians(60.0)
    bpy.context.scene.collection.objects.link(other)
    bpy.context.scene.camera = other
    bpy.context.view_layer.update()
    assert node.inputs[core.LOD_PIXEL_SIZE.name].default_value == pytest.approx(2 * math.tan(math.radians(30.0)) / 96)


@pytest.mark.osl
@pytest.mark.parametrize("variant", ["footprint", "footprint steps"])
def test_osl_footprint_lod_matches_numpy_from_cycles_derivatives(tmp_path, variant):
    plane, camera, height = _scene(tmp_path)
    values = _values(camera, RESOLUTION)
    lod.osl_material(plane, height, variant, values, refinement="none")
    rays = lod.Rays(camera, RESOLUTION)
    fade = _fade(rays, "osl", values)[rays.covered]
    assert fade.min() == 0 and fade.max() == 1 and ((fade > 0) & (fade < 1)).mean() > 0.1
    _assert_matches_mirror("osl", lod.render_uv(RESOLUTION, osl=True), rays, variant, values, "osl", "none")
