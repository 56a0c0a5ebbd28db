# SPDX-License-Identifier: GPL-3.0-or-later
"""The exact brick tracer (numpy): against a dense brute-force march, the POM tracer, extremes."""

import math

import numpy as np
import pytest

from bumpkit.addon.core import brick, brick_trace, pom

pytestmark = pytest.mark.numpy

F = np.float32
TEXELS = 1024  # error unit: texels of a 1024² map
EDGE_CELLS = 2e-3  # a hit this close to a piece boundary counts as an edge pixel


def views(count, deg, seed=1):
    rng = np.random.default_rng(seed)
    t, a = math.radians(deg), rng.uniform(0, 2 * np.pi, count)
    return np.stack([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.full(count, np.cos(t))], -1).astype(F)


def brute_force(uv, view, depth, values, steps=4096, chunk=128):
    """First hit by a dense march in float64 ray heights over the brick heights, then bisection.

    The march samples the ray at heights 1 − k/steps, k = 1..steps, and keeps the first sample
    below the surface; it tests ``chunk`` samples of every ray still above at once, which finds
    the same first sample as a step-by-step loop."""
    p = pom.parallax(view, depth).astype(np.float64)
    uv = uv.astype(np.float64)

    def above(h, rays=slice(None)):
        """Whether ray heights ``h`` ((N,) or (N, K), of the rays ``rays``) lie above the surface."""
        point = uv[rays][..., None, :] + (h - 1)[..., None] * p[rays][..., None, :] if h.ndim == 2 \
            else uv[rays] + (h - 1)[:, None] * p[rays]
        return h - brick.brick_height(point[..., 0].astype(F), point[..., 1].astype(F), **values) > 0

    count = len(uv)
    low, high = np.zeros(count), np.ones(count)
    below_at_top = ~above(np.ones(count))
    marching = np.flatnonzero(~below_at_top)
    for first in range(1, steps + 1, chunk):
        if not len(marching):
            break
        k = np.arange(first, min(first + chunk, steps + 1))
        below = ~above(np.broadcast_to(1 - k / steps, (len(marching), len(k))), marching)
        hit = below.any(-1)
        h = 1 - k[below.argmax(-1)[hit]] / steps
        low[marching[hit]], high[marching[hit]] = h, h + 1 / steps
        marching = marching[~hit]
    low[below_at_top] = high[below_at_top] = 1.0
    for _ in range(45):
        mid = (low + high) / 2
        hit = ~above(mid)
        low, high = np.where(hit, mid, low), np.where(hit, high, mid)
    return high, uv + (high - 1)[:, None] * p


def near_edge(uv, values, march=None):
    """Points within EDGE_CELLS of a piece boundary (row, bed joint, head joint), or within two
    march steps of :func:`brute_force` (``march``: its ``(view, depth, steps)``), which can step
    over a sliver of a piece narrower than that."""
    p = {**brick.DEFAULTS, **values}
    fx, fy, *_ = brick.brick_cells(uv[:, 0].astype(F), uv[:, 1].astype(F), p["bricks_x"], p["bricks_y"])
    mx, my = brick.mortar_shares(p["mortar"], p["bricks_x"], p["bricks_y"], p["equal_joints"])
    lines_x, lines_y = np.array([0, 1 - mx, 1]), np.array([0, 1 - my, 1])
    dx = np.abs(fx[:, None] - lines_x).min(-1)
    dy = np.abs(fy[:, None] - lines_y).min(-1)
    limit = EDGE_CELLS
    if march is not None:
        view, depth, steps = march
        p = np.abs(pom.parallax(view, depth)) * np.array([p["bricks_x"], p["bricks_y"]])
        limit = np.maximum(EDGE_CELLS, 2 * p.max(-1) / steps)
    return np.minimum(dx, dy) < limit


@pytest.mark.slow
@pytest.mark.parametrize("view_deg", [0.0, 45.0, 70.0, 85.0])
@pytest.mark.parametrize("values", [{}, {"equal_joints": True, "tilt": 1.0, "seed": 3}])
def test_exact_against_a_brute_force_march(view_deg, values):
    uv = np.random.default_rng(2).random((600, 2)).astype(F)
    view = views(len(uv), view_deg)
    result = brick_trace.trace_bricks(uv, view, depth=0.03, cell_steps=32, **values)
    h_truth, uv_truth = brute_force(uv, view, 0.03, values)
    error = np.abs(result.uv - uv_truth).max(-1) * TEXELS
    edge = near_edge(uv_truth, values) | near_edge(result.uv, values)
    assert error[~edge].max() < 2e-4, (view_deg, error[~edge].max())  # two float32 ulps of UV near 1
    assert edge.mean() < 0.35  # the edge pixels (walls and near-corner slivers) stay a minority
    assert np.percentile(error, 95) < 0.05  # walls: the hit sits NUDGE cells inside the wall's brick
    assert result.steps.max() < 32


def test_agrees_with_the_pom_tracer_at_many_steps():
    uv = np.random.default_rng(5).random((800, 2)).astype(F)
    view = views(len(uv), 60.0)
    exact = brick_trace.trace_bricks(uv, view, depth=0.03)
    steps = pom.trace(lambda q: brick.brick_height(q[:, 0], q[:, 1]), uv, view, depth=0.03, min_steps=256,
                      max_steps=256, refinement="secant", refine_steps=8)
    error = np.abs(exact.uv - steps.uv).max(-1) * TEXELS
    assert np.median(error) < 1e-3
    assert np.percentile(error, 90) < 0.05, np.percentile(error, 90)


def test_the_bound_covers_the_rays_and_past_it_the_ray_stops_at_a_boundary():
    uv = np.random.default_rng(7).random((2000, 2)).astype(F)
    for deg in (45.0, 70.0, 80.0):
        bound = brick_trace.cell_steps_bound(0.03, deg, {})
        full = brick_trace.trace_bricks(uv, views(len(uv), deg), depth=0.03, cell_steps=64)
        assert full.steps.max() <= bound, (deg, full.steps.max(), bound)
    view = views(len(uv), 85.0)
    full = brick_trace.trace_bricks(uv, view, depth=0.03, cell_steps=64)
    short = brick_trace.trace_bricks(uv, view, depth=0.03, cell_steps=2)
    cut = full.steps > 2
    assert cut.any()
    assert np.all(short.height[cut] >= full.height[cut])  # stopped early: never deeper than the hit
    np.testing.assert_array_equal(short.uv[~cut], full.uv[~cut])


@pytest.mark.slow
def test_extremes():
    uv = np.random.default_rng(9).random((300, 2)).astype(F)
    grazing = views(len(uv), 89.9)
    result = brick_trace.trace_bricks(uv, grazing, depth=0.03, cell_steps=64)
    assert np.isfinite(result.uv).all() and ((result.height >= 0) & (result.height <= 1)).all()
    flat = brick_trace.trace_bricks(uv, views(len(uv), 70.0), depth=0.0)
    np.testing.assert_array_equal(flat.uv, uv)  # Depth 0: no parallax
    head_on = brick_trace.trace_bricks(uv, views(len(uv), 0.0), depth=1.0)
    np.testing.assert_allclose(head_on.height, brick.brick_height(uv[:, 0], uv[:, 1]), atol=1e-6)
    for values in ({"bricks_x": 1, "bricks_y": 1}, {"bricks_x": 3.5, "bricks_y": 5.5}, {"mortar": 0.0}, {"mortar": 1.0},
                   {"tilt": 1.0, "height_variance": 1.0}, {"tilt": 1.0, "height_variance": 1.0, "mortar_depth": 1.0}):
        view = views(len(uv), 70.0)
        result = brick_trace.trace_bricks(uv, view, depth=1.0, cell_steps=64, **values)
        h_truth, uv_truth = brute_force(uv, view, 1.0, values, steps=2048)
        march = (view, 1.0, 2048)
        edge = near_edge(uv_truth, values, march) | near_edge(result.uv, values, march)
        error = np.abs(result.uv - uv_truth).max(-1) * TEXELS
        assert error[~edge].max() < 1e-3, (values, error[~edge].max())
    # bricks clamped at 0 over a mortar at 0: rays that reach the bottom end there
    clamped = {"tilt": 1.0, "height_variance": 1.0, "mortar_depth": 1.0}
    view = views(len(uv), 45.0)
    result = brick_trace.trace_bricks(uv, view, depth=0.5, cell_steps=64, **clamped)
    h_truth, _ = brute_force(uv, view, 0.5, clamped, steps=2048)
    bottom = h_truth < 1e-6
    assert bottom.sum() > 10 and (result.height[bottom] < 1e-5).mean() > 0.95
    mortar_only = brick_trace.trace_bricks(uv, views(len(uv), 70.0), depth=0.5, mortar=1.0, mortar_depth=0.25)
    np.testing.assert_allclose(mortar_only.height, 0.75, atol=1e-6)


@pytest.mark.parametrize("options, message", [
    ({"bevel": 0.01}, "bevel=0.01: the exact brick tracer allows only 0"),
    ({"cell_steps": 0}, "cell_steps=0: allowed is a whole number 1 to 64"),
    ({"cell_steps": True}, "cell_steps=True: allowed is a whole number 1 to 64"),
    ({"cell_steps": 65}, "cell_steps=65: allowed is a whole number 1 to 64"),
    ({"depth": -1}, "depth=-1.0: allowed is 0 to 10 depth units"),
    ({"tilt": 2}, "tilt=2: allowed is 0 to 1"),
])
def test_bad_input(options, message):
    uv = np.zeros((1, 2), F)
    with pytest.raises(ValueError, match=message):
        brick_trace.trace_bricks(uv, views(1, 30.0), **options)


def test_normals_are_the_hit_piece_planes_and_walls_face_the_ray():
    uv = np.random.default_rng(11).random((1500, 2)).astype(F)
    view = views(len(uv), 70.0)
    values = {"tilt": 0.5}
    trace, normal = brick_trace.trace_bricks(uv, view, depth=0.05, normals=True, **values)
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0, atol=1e-6)
    on_wall = normal[:, 2] == 0
    assert 0.01 < on_wall.mean() < 0.5
    assert np.all((normal[on_wall, :2] * view[on_wall, :2]).sum(-1) > 0)  # the wall faces the eye
    flat = ~on_wall & ~near_edge(trace.uv, values)
    texel = 1e-4
    reference = pom.hit_normal(lambda q: brick.brick_height(q[:, 0], q[:, 1], **values), trace.uv[flat],
                               scheme="central", texel=(texel, texel), depth=0.05)
    np.testing.assert_allclose(normal[flat], reference, atol=2e-3)


@pytest.mark.parametrize("values, depth", [
    ({"bricks_x": 24, "bricks_y": 60, "equal_joints": True}, 0.0015),  # the sidebar's wall
    ({"bricks_x": 24, "bricks_y": 60, "equal_joints": True}, 0.02),
    ({"equal_joints": True, "tilt": 1.0, "seed": 3}, 0.05),
    ({"mortar": 1.0}, 0.1),
    ({"mortar": 0.5, "bricks_x": 3, "bricks_y": 7}, 0.2),
    ({"tilt": 1.0, "height_variance": 1.0, "mortar_depth": 1.0}, 0.3),
])
def test_the_whole_count_bound_covers_every_ray_up_to_its_view_angle(values, depth):
    """Random rays up to 80° (half of them at 80°, any azimuth) never need more stages than
    ``cell_steps_bound``; at the sidebar's wall the bound is reached (5 of the 7 the per-row
    count gave), so it cannot be lower."""
    rng = np.random.default_rng(3)
    count = 40_000
    uv = rng.random((count, 2)).astype(F)
    deg = np.where(rng.random(count) < 0.5, 80.0, rng.uniform(0.0, 80.0, count))
    t, a = np.radians(deg), rng.uniform(0.0, 2.0 * np.pi, count)
    view = np.stack([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)], -1).astype(F)
    bound = brick_trace.cell_steps_bound(depth, 80.0, values)
    used = brick_trace.trace_bricks(uv, view, depth=depth, cell_steps=min(64, bound + 8), **values).steps
    assert used.max() <= bound, (used.max(), bound)
    if depth == 0.0015:
        assert bound == used.max() == 5
