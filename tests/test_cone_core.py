# SPDX-License-Identifier: GPL-3.0-or-later
"""Cone maps (core.cone) and the numpy cone search: the cones never hold the height field,
the extremes (flat, one spike), bad input, and the search against the linear one."""

import math

import numpy as np
import pytest

from bumpkit.addon.core import cone, pom

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def rough_field(size=48, seed=5):
    """Smooth hills plus texel noise and a few one-texel walls: every kind of cone."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    field = 0.4 + 0.25 * np.sin(2 * math.pi * x) * np.cos(4 * math.pi * y) + 0.1 * rng.random((size, size))
    field[size // 3, 5: size - 5] = 1.0
    field[8: size - 8, size // 2] = 0.95
    return field.astype(np.float32)


def wrapped_distance(a, b, size, wrap):
    d = np.abs(a - b).astype(np.float64)
    return np.minimum(d, size - d) if wrap else d


@pytest.mark.parametrize("wrap", [True, False])
def test_no_texel_rises_into_another_texels_cone(wrap):
    heights = rough_field()
    size = heights.shape[0]
    ratios = cone.cone_ratios(heights, wrap=wrap)
    rng = np.random.default_rng(1)
    apex = rng.integers(0, size, (200_000, 2))
    other = rng.integers(0, size, (200_000, 2))
    dy, dx = (wrapped_distance(apex[:, i], other[:, i], size, wrap) for i in range(2))
    distance = np.hypot(dx, dy) / size  # UV units
    rise = heights[other[:, 0], other[:, 1]].astype(np.float64) - heights[apex[:, 0], apex[:, 1]]
    cone_top = ratios[apex[:, 0], apex[:, 1]].astype(np.float64) * rise  # the cone's radius at that rise
    assert (rise > 0).sum() > 50_000
    assert (distance[rise > 0] >= cone_top[rise > 0] * (1 - 1e-6)).all()
    # and every texel of the apex' neighbourhood: the nearest ones decide most cones
    for dy in range(-4, 5):
        for dx in range(-4, 5):
            shifted = np.roll(heights, (-dy, -dx), (0, 1)) if wrap else None
            if shifted is None:
                continue
            rise = shifted.astype(np.float64) - heights
            inside = rise > 0
            assert (math.hypot(dx, dy) / size >= ratios[inside] * rise[inside] * (1 - 1e-6)).all(), (dy, dx)


def test_the_cones_are_not_needlessly_narrow():
    """Against the exact texel-centre cones (brute force): at least half as wide, most nearly equal."""
    heights = rough_field(size=24, seed=2).astype(np.float64)
    size = heights.shape[0]
    ratios = cone.cone_ratios(heights, wrap=True, bilinear=False)
    ys, xs = np.mgrid[0:size, 0:size]
    exact = np.full(heights.shape, cone.CONE_MAX)
    for y in range(size):
        for x in range(size):
            dy, dx = wrapped_distance(ys, y, size, True), wrapped_distance(xs, x, size, True)
            rise = heights - heights[y, x]
            higher = rise > 0
            if higher.any():
                exact[y, x] = min(cone.CONE_MAX, (np.hypot(dx, dy)[higher] / size / rise[higher]).min())
    share = ratios / exact
    assert (share <= 1 + 1e-6).all() and share.min() >= 0.5 and np.median(share) > 0.95


def test_a_flat_field_has_the_widest_cones_and_a_spike_the_exact_ones():
    flat = np.full((32, 32), 0.4, np.float32)
    assert (cone.cone_ratios(flat) == np.float32(cone.CONE_MAX)).all()
    size = 64
    spike = np.zeros((size, size), np.float32)
    spike[20, 30] = 1.0
    ratios = cone.cone_ratios(spike, wrap=False, bilinear=False)
    ys, xs = np.mgrid[0:size, 0:size]
    exact = np.minimum(np.hypot(ys - 20, xs - 30) / size, cone.CONE_MAX)  # rise 1: the distance itself
    exact[20, 30] = cone.CONE_MAX  # nothing is higher than the spike
    near = np.hypot(ys - 20, xs - 30) <= cone.EXACT_RADIUS + 1  # compared one by one, and no ring is nearer
    np.testing.assert_allclose(ratios[near], exact[near], rtol=1e-6)
    # further away a ring (r, R] counts at distance r + 1: at worst R·√2 / (r + 1) narrower
    assert (ratios <= exact * (1 + 1e-6)).all() and (ratios >= exact / (cone.RING_GROWTH * math.sqrt(2))).all()
    # read between texel centres the spike's widest cone would reach over its neighbours: narrowed
    robust = cone.cone_ratios(spike, wrap=False)
    assert robust[20, 30] == pytest.approx(1 / size) and robust[0, 0] == pytest.approx(ratios[1, 1])


@pytest.mark.parametrize("bad, message", [
    (np.zeros((8, 12)), r"height: shape \(8, 12\): allowed is a square image of 1 to 8192 texels a side"),
    (np.zeros((0, 0)), r"height: shape \(0, 0\): allowed is a square image"),
    (np.zeros(16), r"height: shape \(16,\): allowed is a square image"),
    (np.where(np.eye(8) > 0, np.nan, 0.5), r"height: 8 texels are NaN or infinite: allowed are finite heights"),
    (np.array([["a", "b"], ["c", "d"]]), r"height: dtype <U1: allowed are real numbers"),
])
def test_bad_heights_are_refused_in_one_line(bad, message):
    with pytest.raises(ValueError, match=message) as error:
        cone.cone_map(bad)
    assert "\n" not in str(error.value)


def test_the_cone_map_holds_the_height_and_its_cones():
    heights = rough_field(16)
    packed = cone.cone_map(heights)
    assert packed.shape == (16, 16, 2) and packed.dtype == np.float32
    np.testing.assert_array_equal(packed[..., 0], heights)
    np.testing.assert_array_equal(packed[..., 1], cone.cone_ratios(heights))


def test_the_cone_search_skips_no_thin_wall_the_truth_has():
    """Rays at 70° over walls one texel wide: with 16 stages the cone search misses far fewer rays than a linear search of 16 steps: it hits where linear
    searches of 128 and 256 steps agree (rays grazing a wall's top are left out).
    (Its least drop still steps over some wall tops: > 1 texel off on ~13 % against ~42 %.)"""
    size = 64
    heights = np.full((size, size), 0.1, np.float32)
    heights[:, 10::12] = 1.0
    sample = pom.bilinear_sampler(heights)
    cones = pom.bilinear_sampler(cone.cone_ratios(heights))
    rng = np.random.default_rng(4)
    uv = rng.random((4000, 2)).astype(np.float32)
    t = math.radians(70.0)
    view = np.tile([math.sin(t), 0.0, math.cos(t)], (len(uv), 1)).astype(np.float32)
    options = dict(depth=0.1, refinement="secant", refine_steps=3)
    fine, finer = (pom.trace(sample, uv, view, min_steps=n, max_steps=n, **options).uv for n in (128, 256))
    settled = np.abs(fine - finer).max(-1) * size < 0.01
    assert settled.mean() > 0.9

    def missed(result):  # share of the settled rays off by more than a texel
        return ((np.abs(result.uv - finer).max(-1) * size)[settled] > 1.0).mean()

    traced = missed(pom.trace(sample, uv, view, min_steps=4, max_steps=16, search="cone", sample_cone=cones,
                              **options))
    linear = missed(pom.trace(sample, uv, view, min_steps=4, max_steps=16, **options))
    print(f"off by > 1 texel: cone {traced:.2%}, linear {linear:.2%}")
    assert traced < linear / 3


def test_the_cone_search_needs_cones_and_frozen_spare_stages():
    sample = pom.bilinear_sampler(np.zeros((4, 4), np.float32))
    uv, view = np.zeros((1, 2), np.float32), np.array([[0.0, 0.0, 1.0]], np.float32)
    with pytest.raises(ValueError, match="search='cone' needs sample_cone"):
        pom.trace(sample, uv, view, search="cone")
    with pytest.raises(ValueError, match="search='cones': allowed are linear, cone"):
        pom.trace(sample, uv, view, search="cones")
    with pytest.raises(ValueError, match="spare_stages='halve' with search='cone'"):
        pom.trace(sample, uv, view, search="cone", sample_cone=sample, spare_stages="halve")


def crossings_inside_cones(heights, ratios, count=20000, samples=600, seed=0):
    """Per random downward ray from a random height on a random cone's axis to that cone's
    boundary (any heading, 0.01 to 30 UV units sideways per unit of height): how often it
    crosses the bilinear surface, (count,) int."""
    sample, cones = pom.bilinear_sampler(heights), pom.bilinear_sampler(ratios)
    rng = np.random.default_rng(seed)
    uv = rng.random((count, 2)).astype(np.float32)
    ground, ratio = sample(uv), cones(uv)
    above = (rng.random(count) * (1.2 - ground)).astype(np.float32)
    heading = rng.random(count) * 2 * math.pi
    sideways = (10 ** rng.uniform(-2, 1.5, count)).astype(np.float32)
    drop = ratio * above / (ratio + sideways)  # to the cone's boundary
    step = np.stack([np.cos(heading), np.sin(heading)], -1) * (drop * sideways)[:, None]
    crossings, was_above = np.zeros(count, int), None
    for t in np.linspace(0, 1, samples):
        point = (uv + t * step).astype(np.float32)
        now_above = ground + above - t * drop > sample(point)
        if was_above is not None:
            crossings += now_above != was_above
        was_above = now_above
    return crossings


def test_no_downward_ray_inside_a_relaxed_cone_leaves_the_relief_again():
    heights = rough_field()
    relaxed = cone.cone_ratios(heights, kind="relaxed")
    crossings = crossings_inside_cones(heights, relaxed)
    assert (crossings <= 1).all()
    assert (crossings == 1).mean() < 0.01  # most such rays stay above the surface all along


def test_a_relaxed_cone_reaches_over_faces_turned_towards_its_apex():
    """A flat block of height 1 on a floor: conservative cones on the floor end at the block's
    face, relaxed ones reach further (the face and the flat top cannot be left by a ray heading in,
    only its edges beside it), though not by much; nowhere is a relaxed cone narrower."""
    heights = np.zeros((64, 64), np.float32)
    heights[20:41, 20:41] = 1.0
    conservative = cone.cone_ratios(heights, wrap=False)
    relaxed = cone.cone_ratios(heights, wrap=False, kind="relaxed")
    assert (relaxed >= conservative).all()
    assert conservative[30, 15] == pytest.approx(4 / 64)  # narrowed to its neighbour 4 texels from the face
    assert relaxed[30, 15] == pytest.approx(5 / 64)  # the edge texel (25, 20) beside it, narrowed likewise
    floor = heights == 0
    assert np.median(relaxed[floor] / conservative[floor]) > 1.1
    assert (relaxed[21:40, 21:40] == np.float32(cone.CONE_MAX)).all()  # nothing higher than the top


def test_a_cone_kind_is_one_of_two():
    with pytest.raises(ValueError, match=r"^kind='loose': allowed are conservative, relaxed$"):
        cone.cone_map(np.zeros((4, 4)), kind="loose")
