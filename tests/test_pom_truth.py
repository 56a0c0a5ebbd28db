# SPDX-License-Identifier: GPL-3.0-or-later
"""Ground truth at real view angles (an unstretched plane), and the tracer's error against it."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.bench import pom as bench
from bumpkit.addon.core import pom as core
from bumpkit.addon.render.displacement import displaced_plane

PIXELS = 48 * 48
SMALL = bench.Relief("fbm32", bench.fbm_image(32, seed=5))  # 32² texels: a mesh of 4 cuts per texel is cheap


def _flat_scene(camera_kind, view):
    render.reset()
    plane = render.uv_plane(size=bench.PLANE, name="Relief")
    camera, resolution = bench.framed_camera(camera_kind, view, PIXELS)
    return plane, camera, resolution


def _mesh(relief, camera_kind, view, cuts):
    uv, alpha, _, _, resolution = bench.truth_render(relief, camera_kind, view, cuts=cuts, pixels=PIXELS)
    return uv, alpha, resolution


@pytest.mark.parametrize("camera_kind, view", [("ortho", 70.0), ("perspective", 45.0)])
def test_camera_rays_are_the_rays_cycles_renders(camera_kind, view):
    """The numpy pixel-centre rays (perspective, shifted frame) hit the plane where Cycles does."""
    plane, camera, resolution = _flat_scene(camera_kind, view)
    _, tree, emission = render.emission_material(obj=plane)
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], emission.inputs["Color"])
    result = render.render(resolution=resolution)
    uv, covered, clear = bench.plane_hits(*bench.camera_rays(camera, *resolution), plane, (bench.PLANE, bench.PLANE))
    assert np.array_equal(covered[clear], result.alpha[clear] > 0.5)
    inside = covered & clear
    assert inside.mean() > 0.4  # the frame is filled at this steep view too
    assert np.abs(result.rgb[..., :2][inside] - uv[inside]).max() < 1e-5


def test_the_view_angle_is_real_the_plane_unstretched():
    """At 70° the plane shows foreshortened by cos 70° (the image is wide and low), not stretched."""
    plane, camera, (width, height) = _flat_scene("ortho", 70.0)
    assert tuple(plane.scale) == (1.0, 1.0, 1.0)
    back = np.array(camera.matrix_world, np.float64)[:3, 2]
    assert np.degrees(np.arccos(back[2] / np.linalg.norm(back))) == pytest.approx(70.0, abs=1e-6)
    foreshortened = (bench.PLANE * np.cos(np.radians(70.0)) + bench.DEPTH * bench.PLANE * np.sin(np.radians(70.0)))
    assert height / width == pytest.approx(foreshortened / bench.PLANE, rel=0.08)


def test_exact_bilinear_truth_agrees_with_the_displaced_mesh_and_is_not_flat():
    """Two independent truths: the exact cast of the bilinear relief and a mesh of 4 cuts per
    texel rendered by Cycles (its triangles are what remains between them)."""
    mesh_uv, mesh_alpha, resolution = _mesh(SMALL, "ortho", 70.0, cuts=128)
    _, camera, _ = _flat_scene("ortho", 70.0)
    uv, hit = bench.cast_bilinear(SMALL.image, *bench.camera_rays(camera, *resolution), depth=bench.DEPTH)
    agreement = bench.metrics(mesh_uv, mesh_alpha, uv, hit.astype(np.float32), texels=SMALL.texels)
    # measured (bpy 5.3.0): p95 0.0071, p99 0.013 texel, silhouettes identical
    assert agreement["uv_error_texels_p95"] < 0.03 and agreement["uv_error_texels_p99"] < 0.06
    assert agreement["silhouette_mismatch_pct"] < 0.5 and agreement["nan_pixels"] == 0
    plane = bpy.data.objects["Relief"]
    flat_uv, covered, _ = bench.plane_hits(*bench.camera_rays(camera, *resolution), plane, (bench.PLANE, bench.PLANE))
    flat = bench.metrics(flat_uv, covered.astype(np.float32), uv, hit.astype(np.float32), texels=SMALL.texels)
    assert flat["uv_error_texels_median"] > 1.0  # the relief moves the hit (measured: 2.4 texels)


def test_exact_cast_of_a_single_step_and_a_plane():
    """Hand-checked hits: a flat relief at height 0.5 and a step from 0 to 1 between two texels."""
    origins = np.array([[0.0, -0.3, 1.0], [0.0, 0.0, 1.0]])
    direction = np.array([0.0, 0.6, -0.8])  # 36.87° from the normal, towards +V
    depth = 0.25  # UV units: height 0 lies 0.5 scene units below the plane
    uv, hit = bench.cast_bilinear(np.full((4, 4), 0.5, np.float32), origins, direction, depth=depth)
    # the ray reaches z = 0 after 1.25 units, then z = -0.25 (height 0.5) after 0.3125 more
    expected_y = origins[:, 1] + 0.6 * (1.25 + 0.3125)
    assert hit.all() and np.allclose(uv[:, 1], expected_y / bench.PLANE + 0.5, atol=1e-12)
    step = np.zeros((2, 2), np.float32)
    step[:, 1] = 1.0  # right column on top: bilinear ramp between the texel centres u = 0.25 and 0.75
    uv, hit = bench.cast_bilinear(step, np.array([[-0.5, 0.0, 1.0]]), np.array([0.0, 0.0, -1.0]), depth=depth)
    assert hit.all() and np.allclose(uv, [[0.25, 0.5]])  # straight down onto h = 0 at u = 0.25
    uv, _ = bench.cast_bilinear(step, np.array([[0.0, 0.0, 1.0]]), np.array([0.0, 0.0, -1.0]), depth=depth)
    assert np.allclose(uv, [[0.5, 0.5]])


# measured (bpy 5.3.0, 48² pixels, the 32² fBm): 32 steps + secant p95 0 and p99 ≤ 4.7e-4 texel
# at 45° and 70°; 4 steps without refinement p95 0.75 (45°) to 1.39 texels (70°)
@pytest.mark.parametrize("camera_kind, view", [("ortho", 45.0), ("ortho", 70.0), ("perspective", 70.0)])
def test_tracer_reaches_the_targets_against_the_exact_truth(camera_kind, view):
    plane, camera, resolution = _flat_scene(camera_kind, view)
    bpy.context.view_layer.update()
    truth_uv, hit = bench.cast_bilinear(SMALL.image, *bench.camera_rays(camera, *resolution), depth=bench.DEPTH)
    truth = (truth_uv, hit.astype(np.float32))

    def traced(steps, refinement):
        uv, alpha = bench.numpy_trace(camera, plane, resolution, steps, refinement, height=SMALL.height())
        return bench.metrics(uv, alpha, *truth, texels=SMALL.texels)

    refined = traced(32, "secant")
    assert refined["uv_error_texels_p95"] <= 1e-3 and refined["uv_error_texels_p99"] <= 2e-3
    assert refined["nan_pixels"] == 0
    coarse = traced(4, "none")
    assert coarse["uv_error_texels_p95"] > 0.5  # the metric does tell a coarse search apart


def test_demo_relief_mesh_truth_at_a_real_angle_and_its_own_resolution():
    """The demo's truth is a mesh; halving its cuts moves the block's walls, which the edge
    pixels see far more than the rest."""
    demo = bench.relief_named("demo")
    fine_uv, fine_alpha, _ = _mesh(demo, "ortho", 70.0, cuts=256)
    coarse_uv, coarse_alpha, _ = _mesh(demo, "ortho", 70.0, cuts=128)
    own = bench.metrics(coarse_uv, coarse_alpha, fine_uv, fine_alpha, edges=demo.edges())
    assert own["edge_pixels"] > 20 and own["nan_pixels"] == 0
    # measured: median 7.7e-5, edge pixels p99 4.1 texels
    assert own["uv_error_texels_median"] < 1e-3 and own["edge_error_texels_p99"] > 1.0


def test_metrics_split_edge_pixels_and_flag_figures_at_truth_resolution():
    truth_uv = np.zeros((1, 4, 2), np.float32) + np.float32([0.5, 0.5])
    truth_uv[0, :2, 0] = 0.1  # two pixels far from the wall
    uv = truth_uv.copy()
    uv[0, 3, 0] += 3 / 256  # three texels off, next to the wall
    alpha = np.ones((1, 4), np.float32)
    edges = np.zeros((256, 256), bool)
    edges[:, 126:130] = True  # a wall at u = 0.5
    measured = bench.metrics(uv, alpha, truth_uv, alpha, texels=256, edges=edges)
    assert measured["edge_pixels"] == 2 and measured["uv_error_texels_max"] == pytest.approx(3.0, rel=1e-4)
    assert measured["share_over_1_texel"] == 0.25 and measured["uv_error_texels_median"] == 0.0
    assert measured["edge_error_texels_p99"] == pytest.approx(2.97, rel=1e-3)
    floor = {"uv_error_texels_median": 1e-4, "uv_error_texels_max": 0.1}
    assert bench.at_truth_resolution(measured, floor) == ["uv_error_texels_median"]


def test_edge_texels_reach_two_texels_past_each_side_of_a_wall():
    walls = bench.relief_named("walls")
    row = walls.image.shape[0] // 2 + 5  # crosses the one-texel walls along V, away from the spikes
    column = int(np.flatnonzero(walls.image[row] == 1.0)[0])
    near = walls.edges()[row]
    assert near[column - 3: column + 4].all()  # the texels on both sides of each jump, then 2 more
    assert not near[column - 4] and not near[column + 4]
    assert not bench.relief_named("fbm256").edges().any()  # the fBm has no discontinuity


def test_displaced_plane_refuses_bad_options():
    with pytest.raises(ValueError, match="mode='voxel'"):
        displaced_plane(core.demo_height, mode="voxel")
    with pytest.raises(ValueError, match="cuts=0"):
        displaced_plane(core.demo_height, cuts=0)
    with pytest.raises(ValueError, match="height_group=None"):
        displaced_plane(core.demo_height, mode="adaptive")
    with pytest.raises(ValueError, match="camera='fisheye'"):
        bench.framed_camera("fisheye", 45.0)


@pytest.mark.numpy
def test_a_wrapped_cast_repeats_the_relief_beyond_its_tile():
    """``wrap``: the relief repeats every ``plane`` scene units over ``extent``; a grazing ray
    shifted by one repeat meets the same relief one UV unit further, and inside the centre
    tile the wrapped cast is the clamped one's wherever the ray stays in that tile."""
    rng = np.random.default_rng(3)
    origins = np.stack([rng.uniform(-0.9, 0.9, 200), rng.uniform(-0.9, 0.9, 200), np.full(200, 0.5)], -1)
    direction = np.array([0.3, 0.9, -0.3]) / np.linalg.norm([0.3, 0.9, -0.3])
    args = dict(depth=bench.DEPTH, wrap=True, extent=7 * bench.PLANE)
    uv, hit = bench.cast_bilinear(SMALL.image, origins, direction, **args)
    shifted, shifted_hit = bench.cast_bilinear(SMALL.image, origins + [2 * bench.PLANE, -bench.PLANE, 0.0],
                                               direction, **args)
    assert hit.all() and shifted_hit.all()
    assert np.allclose(shifted - uv, [2.0, -1.0], atol=1e-9)
    clamped, _ = bench.cast_bilinear(SMALL.image, origins, direction, depth=bench.DEPTH)
    inside = (np.abs(uv - 0.5).max(-1) < 0.45) & (np.abs(origins[:, :2] / bench.PLANE).max(-1) < 0.45)
    assert inside.sum() > 5 and np.allclose(uv[inside], clamped[inside], atol=1e-9)
    # the rays do cross tile edges: the wrap is what the comparison above reads
    assert (np.floor(uv) != np.floor(origins[:, :2] / bench.PLANE + 0.5)).any()
