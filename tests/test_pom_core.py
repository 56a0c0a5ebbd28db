# SPDX-License-Identifier: GPL-3.0-or-later
"""The numpy tracer: accuracy on a field with a known intersection, and the stiff cases."""

import math

import numpy as np
import pytest

from bumpkit.addon.core import pom

pytestmark = pytest.mark.numpy  # no Blender file: see conftest

def view_at(deg, azimuth_deg=30.0, count=1):
    t, a = math.radians(deg), math.radians(azimuth_deg)
    return np.tile([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)], (count, 1)).astype(np.float32)


def ramp(c0=0.3, c1=0.4):
    return lambda uv: (np.float32(c0) + np.float32(c1) * uv[:, 0]).astype(np.float32)


def exact_ramp_hit(uv0, p, c0=0.3, c1=0.4):
    """Height where uv(h) = uv0 + (h - 1)·p meets H = c0 + c1·u (reference 1)."""
    uv0, p = uv0.astype(np.float64), p.astype(np.float64)
    return (c0 + c1 * uv0[:, 0] - c1 * p[:, 0]) / (1 - c1 * p[:, 0])


@pytest.mark.parametrize("view_deg", [0.0, 45.0, 70.0, 85.0])
def test_refinements_converge_on_a_linear_field(view_deg):
    uv0 = np.random.default_rng(4).random((400, 2)).astype(np.float32)
    view = view_at(view_deg, count=len(uv0))
    p = pom.parallax(view, 0.05)
    exact = exact_ramp_hit(uv0, p)
    delta = 1 / 16
    errors = {}
    for refinement, k in (("none", 0), ("pom", 0), ("binary", 6), ("secant", 2)):
        result = pom.trace(ramp(), uv0, view, depth=0.05, min_steps=16, max_steps=16, refinement=refinement,
                           refine_steps=k)
        errors[refinement] = np.abs(result.height - exact).max()
        expected_uv = uv0 + (result.height[:, None] - 1) * p
        assert np.abs(result.uv - expected_uv).max() < 1e-6  # the UV is the ray's at the hit height
    # a linear search lands within one step below the surface; halvings shrink that; the
    # interpolation is exact on a linear field (float32 rounding only)
    assert errors["none"] <= delta + 1e-6
    assert errors["binary"] <= delta / 2**7 + 1e-6
    assert errors["pom"] < 2e-6 and errors["secant"] < 2e-6


def test_secant_point_is_the_map_range_of_zero_kept_in_the_bracket():
    """Where f's line crosses 0 between a (f > 0) and b (f ≤ 0); Blender's Map Range node gives 0
    for an empty range, and its clamp keeps the point in the bracket where the signs fail."""
    F = np.float32
    a, fa = np.array([0.75, 0.5, 1.0, 0.6, 0.6], F), np.array([0.1, 0.2, 0.0, -0.1, -0.3], F)
    b, fb = np.array([0.5, 0.25, 1.0, 0.4, 0.4], F), np.array([-0.3, 0.0, 0.0, -0.2, -0.1], F)
    m = pom.secant_point(a, fa, b, fb)
    assert m.dtype == F
    assert m[:2] == pytest.approx([0.75 - 0.25 * 0.1 / 0.4, 0.25], abs=1e-7)  # the line's zero; f(b) = 0: b
    assert m[2] == 1.0  # an empty range (a ray starting under the surface): min(a, b)
    assert m[3] == F(0.6) and m[4] == F(0.4)  # failed signs: the line's zero clamped to a, and to b


def test_step_count_follows_the_view_angle():
    z = np.cos(np.radians([0.0, 45.0, 70.0, 85.0, 89.99]))
    n = pom.step_count(z, 4, 32)
    assert n.tolist() == [4.0, 12.0, 22.0, 30.0, 32.0]
    assert (np.diff(n) >= 0).all()


def test_self_shadow_is_lit_on_flat_ground_and_dark_behind_a_wall():
    flat = pom.trace(lambda uv: np.full(len(uv), 0.5, np.float32), np.full((3, 2), 0.5, np.float32),
                     view_at(0.0, count=3), light=np.array([1.0, 0.0, 1.0]), shadow_steps=8)
    assert np.all(flat.shadow == 1.0)

    def wall(uv):  # a tall wall just right of u = 0.5
        return np.where((uv[:, 0] > 0.52) & (uv[:, 0] < 0.6), 1.0, 0.0).astype(np.float32)

    uv0 = np.array([[0.5, 0.5]], np.float32)
    towards = pom.trace(wall, uv0, view_at(0.0), light=np.array([1.0, 0.0, 0.5]), shadow_steps=16, depth=0.05)
    away = pom.trace(wall, uv0, view_at(0.0), light=np.array([-1.0, 0.0, 0.5]), shadow_steps=16, depth=0.05)
    below = pom.trace(wall, uv0, view_at(0.0), light=np.array([0.0, 0.0, -1.0]), shadow_steps=4)
    assert towards.shadow[0] == 0.0 and away.shadow[0] == 1.0 and below.shadow[0] == 0.0


def test_lod_fade_turns_tracing_into_the_plain_uv():
    uv0 = np.random.default_rng(5).random((50, 2)).astype(np.float32)
    view = view_at(60.0, count=50)
    fade = pom.lod_fade(np.linspace(0, 40, 50), 10.0, 20.0)
    result = pom.trace(pom.demo_height, uv0, view, fade=fade)
    far = fade == 1
    assert far.any() and np.array_equal(result.uv[far], uv0[far])
    near = fade == 0
    full = pom.trace(pom.demo_height, uv0, view)
    assert np.array_equal(result.uv[near], full.uv[near])


def test_clamped_rays_leaving_the_tile_become_transparent():
    uv0 = np.array([[0.01, 0.5], [0.5, 0.5], [0.99, 0.5]], np.float32)
    view = view_at(80.0, azimuth_deg=0.0, count=3)  # the ray runs towards -U below the surface
    result = pom.trace(lambda uv: np.zeros(len(uv), np.float32), uv0, view, depth=0.05, clamp_uv=True)
    assert result.alpha.tolist() == [0.0, 1.0, 1.0]


def _bounded(result, uv0, view, depth, reference=1.0):
    for name in ("uv", "height", "depth", "shadow", "alpha"):
        assert np.isfinite(getattr(result, name)).all(), name
    assert (result.height >= 0).all() and (result.height <= 1).all()
    assert (result.shadow >= 0).all() and (result.shadow <= 1).all()
    assert np.isin(result.alpha, (0.0, 1.0)).all()
    reach = np.abs(pom.parallax(view, depth)).max() * max(reference, 1 - reference)
    assert np.abs(result.uv.astype(np.float64) - uv0).max() <= reach * (1 + 1e-5) + 1e-2 * (np.abs(uv0).max() > 1e4)


SPIKE = np.zeros((64, 64), np.float32)
SPIKE[20, 41] = 1.0
STIFF = {
    "view 89.97°, z clamped": dict(view_deg=89.97),
    "depth 0": dict(depth=0.0),
    "depth 10×": dict(depth=0.5),
    "constant 0": dict(height=lambda uv: np.zeros(len(uv), np.float32)),
    "constant 1": dict(height=lambda uv: np.ones(len(uv), np.float32)),
    "one-texel spike": dict(height=pom.closest_sampler(SPIKE)),
    "1 step": dict(min_steps=1, max_steps=1),
    "uv offset 1e5": dict(offset=1e5),
    "mid-level 89.97°, z clamped": dict(view_deg=89.97, reference=0.5),
}


@pytest.mark.parametrize("refinement", pom.REFINEMENTS)
@pytest.mark.parametrize("case", STIFF)
def test_stiff_cases_stay_finite_and_bounded(case, refinement):
    options = dict(STIFF[case])
    uv0 = (np.random.default_rng(6).random((300, 2)) + options.pop("offset", 0.0)).astype(np.float32)
    view = view_at(options.pop("view_deg", 60.0), count=len(uv0))
    height = options.pop("height", pom.demo_height)
    depth = options.pop("depth", 0.05)
    options.setdefault("min_steps", 8)
    options.setdefault("max_steps", 32)
    result = pom.trace(height, uv0, view, depth=depth, refinement=refinement, refine_steps=4,
                       light=np.array([0.3, 0.2, 0.9]), shadow_steps=4, **options)
    _bounded(result, uv0, view, depth, options.get("reference", 1.0))
    if "z clamped" in case:  # view z = cos 89.97° ≈ 5.2e-4: the parallax is that of z = 1e-3, half the unclamped
        assert (view[:, 2] < 1e-3).all()
        assert np.abs(pom.parallax(view, depth)[:, 1]) == pytest.approx(depth * np.abs(view[:, 1]) / 1e-3, rel=1e-5)
    if case == "depth 0":
        assert np.array_equal(result.uv, uv0)
    if case == "constant 1":
        assert (result.height == 1).all() and np.array_equal(result.uv, uv0)
    if case == "constant 0" and refinement in ("none", "pom", "secant"):
        assert (result.height == 0).all()


def test_bad_options_are_refused_with_the_parameter_named():
    uv, view = np.zeros((1, 2), np.float32), view_at(0.0)
    with pytest.raises(ValueError, match="refinement='relief'"):
        pom.trace(pom.demo_height, uv, view, refinement="relief")
    with pytest.raises(ValueError, match="max_steps=0"):
        pom.trace(pom.demo_height, uv, view, max_steps=0)
    with pytest.raises(ValueError, match="min_steps=9: must not exceed max_steps=8"):
        pom.trace(pom.demo_height, uv, view, min_steps=9, max_steps=8)


@pytest.mark.parametrize("option, value, message", [
    ("depth", float("nan"), "depth=nan: allowed is 0 to 10"),
    ("depth", -0.1, "depth=-0.1: allowed is 0 to 10"),
    ("reference", 5.0, "reference=5.0: allowed is 0 to 1"),
    ("reference", True, "reference=True"),
    ("tile", (0.0, 1.0), r"tile\[0\]=0.0: allowed is 1e-09 to 1e\+09"),
    ("tile", (1.0, float("inf")), r"tile\[1\]=inf"),
    ("tile", (1.0,), r"tile=\(1.0,\): allowed are two lengths"),
    ("refine_steps", -3, "refine_steps=-3: allowed is a whole number 0 to 16"),
    ("refine_steps", 2.5, "refine_steps=2.5"),
    ("shadow_steps", 65, "shadow_steps=65: allowed is a whole number 0 to 64"),
    ("shadow_sharpness", float("nan"), "shadow_sharpness=nan"),
    ("max_steps", True, "max_steps=True: allowed is a whole number 1 to 256"),
    ("min_steps", False, "min_steps=False"),
    ("fade", [float("nan")], "fade=.*nan.*: allowed is one value 0 to 1 per pixel"),
    ("fade", [1.5], "fade=.*1.5.*: allowed is one value 0 to 1 per pixel"),
    ("fade", [0.0, 0.0], r"fade=\(2,\): allowed is one value 0 to 1 per pixel, shape \(1,\)"),
])
def test_bad_numbers_are_refused_before_any_nan_is_made(option, value, message):
    uv, view = np.zeros((1, 2), np.float32), view_at(30.0)
    with pytest.raises(ValueError, match=message):
        pom.trace(pom.demo_height, uv, view, **{option: value})
    with pytest.raises(ValueError, match="refine_steps=True"):
        pom.check_count("refine_steps", True, pom.MAX_REFINE)


@pytest.mark.parametrize("refinement", pom.REFINEMENTS)
def test_spare_stages_halve_the_bracket_on_a_linear_field(refinement):
    """Head-on, 4 of 16 stages search; the 12 spare ones halve the bracket: the hit is ~2^12
    times closer without refinement, never worse with one, and the search itself is unchanged."""
    uv0 = np.random.default_rng(8).random((300, 2)).astype(np.float32)
    view = view_at(10.0, count=len(uv0))
    p = pom.parallax(view, 0.05)
    exact = exact_ramp_hit(uv0, p)
    options = dict(depth=0.05, min_steps=4, max_steps=16, refinement=refinement, refine_steps=3)
    frozen = pom.trace(ramp(), uv0, view, **options)
    halved = pom.trace(ramp(), uv0, view, spare_stages="halve", **options)
    assert (frozen.steps == 4).all()
    error_frozen, error_halved = np.abs(frozen.height - exact).max(), np.abs(halved.height - exact).max()
    if refinement == "none":
        assert error_frozen > 0.05 and error_halved < 1e-4
    else:
        assert error_halved <= error_frozen + 2e-6
    if refinement == "none":
        assert (halved.height <= exact + 2e-6).all()  # b stays at or below the surface
    # one stage (steps = max = 1): nothing is spare, halving changes nothing
    single = dict(options, min_steps=1, max_steps=1)
    assert np.array_equal(pom.trace(ramp(), uv0, view, **single).uv,
                          pom.trace(ramp(), uv0, view, spare_stages="halve", **single).uv)
    with pytest.raises(ValueError, match="spare_stages='refine'"):
        pom.trace(ramp(), uv0, view, spare_stages="refine")


@pytest.mark.parametrize("case", STIFF)
def test_stiff_cases_stay_finite_and_bounded_with_halving_spare_stages(case):
    options = dict(STIFF[case])
    uv0 = (np.random.default_rng(9).random((300, 2)) + options.pop("offset", 0.0)).astype(np.float32)
    view = view_at(options.pop("view_deg", 60.0), count=len(uv0))
    height = options.pop("height", pom.demo_height)
    depth = options.pop("depth", 0.05)
    options.setdefault("min_steps", 4)
    options.setdefault("max_steps", 16)
    result = pom.trace(height, uv0, view, depth=depth, refinement="secant", refine_steps=2, spare_stages="halve",
                       light=np.array([0.3, 0.2, 0.9]), shadow_steps=4, **options)
    _bounded(result, uv0, view, depth, options.get("reference", 1.0))
    if "z clamped" in case:  # view z = cos 89.97° ≈ 5.2e-4: the parallax is that of z = 1e-3, half the unclamped
        assert (view[:, 2] < 1e-3).all()
        assert np.abs(pom.parallax(view, depth)[:, 1]) == pytest.approx(depth * np.abs(view[:, 1]) / 1e-3, rel=1e-5)



def test_searched_counts_the_stages_before_the_hit():
    """``Trace.searched`` = m: the ray moved in stages 1..m and is at or below the surface after
    stage m (the node group's "Go k" is m > k): the hit (refinement none) lies m steps Δ down, the
    ray was above the surface one step higher, and below it there (m < Max Steps)."""
    rng = np.random.default_rng(7)
    heights = rng.random((16, 16)).astype(np.float32) * 0.6 + 0.2
    sample = pom.bilinear_sampler(heights)
    count = 400
    uv = rng.random((count, 2)).astype(np.float32)
    view = view_at(60.0, count=count)
    result = pom.trace(sample, uv, view, depth=0.1, min_steps=4, max_steps=16, refinement="none")
    m = result.searched
    assert m.dtype == np.int32 and len(np.unique(m)) > 3 and m.max() < 16
    delta = (np.float32(1) / result.steps.astype(np.float32)).astype(np.float32)
    p = pom.parallax(view, 0.1)

    def f(h):  # above the surface > 0
        return h - sample((uv + (h - np.float32(1))[:, None] * p).astype(np.float32))

    h, above = np.ones(count, np.float32), np.zeros(count, bool)
    for stage in range(1, 17):
        moving = stage <= m
        above |= (stage == m) & (f(h) > 0)  # one step above the hit, before stage m moved it
        h = np.where(moving, np.maximum(h - delta, np.float32(0)), h).astype(np.float32)
    assert np.array_equal(h, result.height)
    assert above[m > 0].all() and (f(result.height) <= 0).all()


def test_texel_footprint_counts_texels_per_pixel_along_the_view():
    # a pixel 0.001 wide at depth 1, seen at depth 10 under view z 0.5: 0.02 scene units along
    # the surface; a UV unit of 2 scene units holds 64 texels, so a texel is 1/32 scene units
    texels = pom.texel_footprint(np.array([10.0, 20.0]), np.array([0.5, 0.5]), 0.001, 2.0, 64)
    assert texels == pytest.approx([0.64, 1.28], rel=1e-6)
    assert pom.texel_footprint([1.0], [-0.3], 1.0, 1.0, 1)[0] == pytest.approx(1 / pom.Z_MIN)  # clamped slant
    # Cycles' derivatives: one radius across the view, stretched by the same slant
    across = np.array([[0.01, 0.0], [0.0, 0.02]])
    assert pom.uv_footprint(across, across[::-1], [0.5, 0.25], 64) == pytest.approx([2.56, 5.12], rel=1e-6)


def test_footprint_fade_scales_the_steps_down_to_one_and_keeps_the_plain_uv():
    assert pom.step_count([0.0, 0.0, 0.0], 8, 32, fade=np.array([0.0, 0.5, 1.0])).tolist() == [32, 16, 1]
    assert pom.step_count([1.0], 8, 32, fade=np.array([0.97])).tolist() == [1]  # at least one step
    uv0 = np.random.default_rng(7).random((60, 2)).astype(np.float32)
    view = view_at(75.0, count=60)
    fade = pom.lod_fade(pom.texel_footprint(np.linspace(0.5, 12, 60), view[:, 2], 0.0005, 1.0, 256), 1.0, 3.0)
    assert fade.min() == 0 and fade.max() == 1 and ((fade > 0) & (fade < 1)).any()
    result = pom.trace(pom.demo_height, uv0, view, fade=fade, step_fade=fade, refinement="secant")
    far, near = fade == 1, fade == 0
    assert np.array_equal(result.uv[far], uv0[far]) and (result.steps[far] == 1).all()
    # one step from the top still finds the plain surface's height (f is linear without parallax)
    assert result.height[far] == pytest.approx(pom.demo_height(uv0[far]), abs=1e-6)
    full = pom.trace(pom.demo_height, uv0, view, refinement="secant")
    assert np.array_equal(result.uv[near], full.uv[near])
    assert (result.steps <= full.steps).all() and (result.steps[fade > 0.1] < full.steps[fade > 0.1]).all()


def test_lod_modes_are_checked():
    assert [pom.check_lod(x) for x in (False, True, "off", "depth", "footprint")] == \
        ["off", "depth", "off", "depth", "footprint"]
    with pytest.raises(ValueError, match="lod='texels': allowed are off, depth, footprint, footprint steps"):
        pom.check_lod("texels")


def test_a_step_fade_alone_keeps_the_parallax():
    uv0 = np.random.default_rng(8).random((40, 2)).astype(np.float32)
    view = view_at(70.0, count=40)
    step_fade = np.linspace(0, 1, 40).astype(np.float32)
    result = pom.trace(pom.demo_height, uv0, view, step_fade=step_fade, refinement="secant")
    full = pom.trace(pom.demo_height, uv0, view, refinement="secant")
    assert result.steps[-1] == 1 and result.steps[0] == full.steps[0]
    assert np.array_equal(result.uv[0], full.uv[0])
    assert np.abs(result.uv[-1] - uv0[-1]).max() > 1e-3  # still offset: one step and the interpolation
    with pytest.raises(ValueError, match="step_fade="):
        pom.trace(pom.demo_height, uv0, view, step_fade=np.full(40, 2.0))
