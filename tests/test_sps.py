# SPDX-License-Identifier: GPL-3.0-or-later
"""SubPixelSurface: numpy reference, node group (Cycles, EEVEE) and OSL agree; stability."""

import math

import bpy
import numpy as np
import pytest

from imagetest import assert_image_close, nonfinite_pixels
from bumpkit import render
from bumpkit.addon import osl_support
from bumpkit.addon.core import sps as core
from bumpkit.node_groups import sps
from bumpkit.node_groups.graph import Graph, count_nodes
from scenes import plane_grid

F32 = np.float32
EEVEE_TOLERANCE = 2.0**-11 + 1e-5  # one float16 ulp in 0.5..1 (EEVEE's passes), plus float32 noise
CYCLES_TOLERANCE = 5e-6  # a few float32 ulps over the chain
# Cycles' OSL evaluates exp, log and atan2 by fast approximations: measured here on bpy 5.3,
# exp to 1.2e-5 relative (100 ulps), log to 3e-6 and atan2 to 9.2e-6 absolute; SVM's are exact
# to an ulp or two. A seed built with them is only that precise in OSL (bounds with 1.5× room).
OSL_FUNCTION_ERROR = {"exp": 1.8e-5, "log": 4.5e-6, "atan2": 1.4e-5}
TIE_SHARE = 0.001  # share of pixels allowed to hash a different cell (seed within rounding of a border)


# helpers ------------------------------------------------------------------------------------
def pixel_uv(width, height):
    """Pixel-centre UVs (H, W, 2) of a plane filling a ``width`` × ``height`` region, row 0 on top."""
    u = ((np.arange(width) + 0.5) / width).astype(F32)
    v = ((np.arange(height) + 0.5) / height)[::-1].astype(F32)
    return np.stack(np.meshgrid(u, v), -1).astype(F32)


def near_tie(uv, *, repeat, stretch, ulps=4, function_error=None, **frame):
    """Pixels where a hashed cell coordinate ``seed · c`` (or RANDOM's ``uv · repeat``) lies
    within ``ulps`` float32 ulps of a cell border.

    An ulp is taken of |x| or, where the seed is a sum of larger terms (the rotation
    ``u·c + v·s``, LINEAR's ``v + ln|cos φ|/k``), of those terms times c: the backends round
    the terms alike only to an ulp or two, so that is the seed's own precision.
    ``function_error``: the backend's error of exp (relative), log and atan2 (absolute)
    where it exceeds an ulp (OSL_FUNCTION_ERROR); it widens the margin of the seeds that use them.
    """
    fe = {"exp": 0.0, "log": 0.0, "atan2": 0.0, **(function_error or {})}
    c, s, along, across = core.brush_frame(uv, repeat=repeat, **frame)
    seed = np.stack([along * F32(stretch), across], -1).astype(F32)
    uv64 = np.abs(np.asarray(uv, np.float64))
    mode = frame.get("mode", "GLOBAL")
    rotated = repeat * uv64.max(-1)
    terms = np.stack([rotated * stretch, rotated], -1)
    relative, extra = np.ones_like(terms), np.zeros_like(terms)
    if mode == "LINEAR":
        k = abs(float(F32(frame.get("twist_deg", 90.0)) * F32(math.pi / 180.0)))
        log_cos = np.abs(np.log(np.maximum(np.abs(c.astype(np.float64)), core.LINEAR_MIN_COS)))
        terms[..., 1] = repeat * np.maximum(uv64[..., 1], log_cos / max(k, 1e-30))
        extra[..., 1] = fe["log"] * repeat / max(k, 1e-30)  # ln|cos φ| / k
    if mode == "RADIAL":  # θ·r and exp(ln r·cos α + θ·sin α): r rounds to an ulp of the UVs
        centre = np.asarray(frame.get("centre", (0.5, 0.5)), np.float64)
        du, dv = uv64[..., 0] - centre[0], uv64[..., 1] - centre[1]
        theta, r = np.arctan2(dv, du), np.hypot(du, dv)
        alpha = math.radians(frame.get("angle_deg", 0.0))
        size = repeat * np.maximum(uv64.max(-1), np.abs(centre).max()) * (1.0 + np.abs(theta))
        terms = np.stack([size * stretch, size], -1)
        argument = np.abs(np.log(np.maximum(r, 1e-12)) * math.cos(alpha)) + np.abs(theta * math.sin(alpha))
        relative[..., 1] = 1.0 + argument
        extra[..., 0] = fe["atan2"] * r * repeat * stretch  # θ·r with θ off by the atan2 error
        extra[..., 1] = np.abs(across) * (fe["exp"] + fe["log"] * abs(math.cos(alpha))  # exp(ln r·cos α + θ·sin α)
                                          + fe["atan2"] * abs(math.sin(alpha)))
    tie = np.zeros(uv.shape[:-1], bool)
    for multiplier in core.LISTING8_MULTIPLIERS:
        x = (seed * F32(multiplier)).astype(np.float64)
        scale = np.maximum(np.abs(x) * relative, terms * float(F32(multiplier)))
        margin = ulps * 2.0**-23 * np.maximum(scale, 1e-30) + extra * float(F32(multiplier))
        tie |= (np.abs(x - np.round(x)) <= margin).any(-1)
    if mode == "RANDOM":
        x = (np.asarray(uv, F32) * F32(repeat)).astype(np.float64)
        tie |= (np.abs(x - np.round(x)) <= ulps * 2.0**-23 * np.abs(x)).any(-1)
    return tie


def sine_tie(uv, *, time, speed, width, frequency=2.0, amplitude=0.5):
    """Pixels whose distance to Listing 11's band edge is within float rounding."""
    uv = np.asarray(uv, np.float64)
    x = (uv[..., 1] - 0.5) * 2 - np.sin((uv[..., 0] + time * speed) * frequency * 2 * np.pi) * amplitude
    return np.abs(np.abs(x) - width / 2) < 1e-5


def compare_normals(actual, expected, tie, *, name, tolerance):
    """Every pixel within ``tolerance`` except near-tie pixels; returns the differing pixels.

    The caller sums them over a test and holds the share to TIE_SHARE (:func:`check_ties`).
    """
    error = np.abs(np.asarray(actual, np.float64) - expected).max(-1)
    bad = error > tolerance
    assert not (bad & ~tie).any(), (
        f"{name}: {int((bad & ~tie).sum())} pixels off by up to {error[bad & ~tie].max():.3g} (tolerance {tolerance:g})")
    return bad


def check_ties(differing, name):
    """At most TIE_SHARE of all pixels differ (each of them a near-tie, see compare_normals)."""
    share = float(np.mean(np.concatenate([np.ravel(d) for d in differing])))
    assert share <= TIE_SHARE, f"{name}: {share:.3%} near-tie pixels differ (allowed {TIE_SHARE:.1%})"


def group_node(tree, group, values):
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    for key, value in values.items():
        node.inputs[key].default_value = value
    return node


def frame_aovs(tree):
    """AOVs "t" (UV tangent) and "nn" (shading normal): the frame the shader really used."""
    tangent = tree.nodes.new("ShaderNodeTangent")
    tangent.direction_type = "UV_MAP"
    render.aov_output(tree, tangent.outputs["Tangent"], "t")
    render.aov_output(tree, tree.nodes.new("ShaderNodeNewGeometry").outputs["Normal"], "nn")
    return {"t": "COLOR", "nn": "COLOR"}


def world(normals, t, n, sign=1.0):
    t, n = np.asarray(t, F32), np.asarray(n, F32)
    return core.to_world(normals, t, (np.cross(n, t) * F32(sign)).astype(F32), n)


def closures(tree):
    counts = count_nodes(tree)
    glossy = counts.get("ShaderNodeBsdfGlossy", 0) + counts.get("ShaderNodeBsdfAnisotropic", 0)
    return counts.get("ShaderNodeBsdfDiffuse", 0), glossy


# numpy reference ----------------------------------------------------------------------------
def test_hash_is_an_exact_permutation_and_patch_rows_are_biased():
    values = np.arange(289, dtype=F32)
    assert sorted(core.permute(values).tolist()) == list(range(289))
    assert np.array_equal(core.permute(values + 289), core.permute(values))  # a ±289 slip is harmless
    rng = np.random.default_rng(6)
    seed = (rng.random((2000, 2)) * 500).astype(F32)
    h = core.height_patch(seed)
    assert h.shape == (2000, 3, 3) and h.dtype == F32
    assert np.allclose(np.round(h * 576) / 576, h, atol=1e-6)  # (k/288)·(±0.5) + 0.5
    assert h[:, [0, 2]].min() >= 0.5 and h[:, 1].max() <= 0.5  # Listing 8: rows 1 and 3 high, row 2 low
    assert 0.2 < h[:, 1].mean() < 0.3 and 0.7 < h[:, 0].mean() < 0.8
    other = core.height_patch(seed, copy=1)
    assert np.mean(other == h) < 0.05  # a patch copy is a different patch


def per_copy_shading(uv, copies, **kwargs):
    """Classic scaled shading of each 9-normal patch copy separately: (points, copies) float64.

    Light and view are fixed in tangent space, off the mirror direction, so every point
    estimates the same expectation and its scatter is the SPS estimate's own error.
    """
    light = core.normalize(F32([0.35, 0.15, 1.0]))
    view = core.normalize(F32([-0.35, -0.1, 1.0]))
    spec, diff = core.sps_normals(uv, samples=9 * copies, angle_deg=30.0, **kwargs)
    each = core.classic_shading(spec[..., None, :], diff[..., None, :], light, view)[..., 0]
    return each.astype(np.float64).reshape(len(uv), copies, 9).mean(-1)


def test_patch_copies_are_independent_and_the_error_falls_as_one_over_root_n():
    """Copy k once hashed p(copy 0's value + k), whose high base-17 digit follows copy 0's:
    mean correlation 0.023 between copies (some pairs 0.8), so 1080 normals were worth a few
    hundred. Now the copies must be uncorrelated and rel_rmse ∝ N^-1/2 against a 2160-normal mean."""
    uv = np.random.default_rng(3).random((600, 2)).astype(F32)
    copies = per_copy_shading(uv, 240)
    pairs = np.corrcoef(copies.T)[~np.eye(240, dtype=bool)]
    assert abs(pairs.mean()) < 0.005 and pairs.max() < 0.3  # sampling noise of 600 points: 0.04
    heights = [core.height_patch((uv * 500).astype(F32), copy=k)[:, 0, 0] for k in range(40)]
    h_pairs = np.corrcoef(heights)[~np.eye(40, dtype=bool)]
    assert np.abs(h_pairs).max() < 0.2
    reference = copies.mean(1)
    counts = np.arange(3, 25, 3)
    spec, diff = core.sps_normals(uv, samples=24, angle_deg=30.0)
    light = core.normalize(F32([0.35, 0.15, 1.0]))
    view = core.normalize(F32([-0.35, -0.1, 1.0]))
    errors = []
    for n in counts:
        estimate = core.classic_shading(spec[:, :n], diff[:, :n], light, view)[..., 0]
        errors.append(np.sqrt(np.mean((estimate - reference) ** 2)) / reference.mean())
    exponent = np.polyfit(np.log(counts), np.log(errors), 1)[0]
    assert -0.6 < exponent < -0.42, (exponent, errors)
    # beyond one patch the copies add up as independent draws: N = 90 vs N = 9
    ratio = (np.sqrt(np.mean((copies[:, :10].mean(1) - reference) ** 2))
             / np.sqrt(np.mean((copies[:, 0] - reference) ** 2)))
    assert abs(ratio / math.sqrt(9 / 90 * (1 - 90 / 2160) / (1 - 9 / 2160)) - 1) < 0.1, ratio
    assert core.sample_entries(9, first_copy=5)[0] == (5, 1, 0)
    with pytest.raises(ValueError, match="first_copy="):
        core.sample_entries(18, first_copy=core.MAX_COPIES - 1)


def test_closed_form_is_listing6_cross_products():
    rng = np.random.default_rng(1)
    h = rng.random((500, 5)).astype(F32)
    strength = 2.5
    got = core.four_neighbour_normal(*h.T, strength)
    c, r, l, a, b = (h.T.astype(np.float64))
    vec = lambda x, y, d: np.stack([np.full_like(d, x), np.full_like(d, y), (d - c) * strength], -1)
    unit = lambda v: v / np.linalg.norm(v, axis=-1, keepdims=True)
    rr, ll, aa, bb = unit(vec(1, 0, r)), unit(vec(-1, 0, l)), unit(vec(0, 1, a)), unit(vec(0, -1, b))
    want = unit(np.cross(rr, aa) - np.cross(ll, aa) - np.cross(rr, bb) + np.cross(ll, bb))
    assert np.abs(got - want).max() < 1e-6


def test_sample_counts_share_the_statistics_and_extremes_stay_finite():
    uv = np.random.default_rng(2).random((1200, 2)).astype(F32)
    spreads = [core.slope_spread(core.sps_normals(uv, samples=n)[0]) for n in (3, 9, 24, 1080)]
    reference = np.array(spreads[-1])
    for spread in spreads[:-1]:
        assert np.allclose(spread, reference, rtol=0.03)
    assert reference[1] > 1.8 * reference[0]  # grooves along the brush: steeper across than along
    assert core.sample_entries(3) == [(0, 1, 0), (0, 1, 1), (0, 1, 2)]  # Listing 10's middle column
    assert sorted((i, j) for _, i, j in core.sample_entries(9)) == [(i, j) for i in range(3) for j in range(3)]
    flat, _ = core.sps_normals(uv, strength=0.0)
    assert np.array_equal(flat, np.broadcast_to(F32([0, 0, 1]), flat.shape))
    spec, diff = core.sps_normals(uv, strength=core.MAX_STRENGTH)
    assert np.isfinite(spec).all() and np.isfinite(diff).all()
    assert np.allclose(np.linalg.norm(spec, axis=-1), 1.0, atol=1e-5)
    steep = core.four_neighbour_normal(*np.eye(5, dtype=F32), core.MAX_STRENGTH)  # unit steps at the largest strength
    assert np.isfinite(steep).all() and np.allclose(np.linalg.norm(steep, axis=-1), 1.0, atol=1e-5)
    for strength in (-1.0, -1e-6, 1e30, np.inf, np.nan):
        with pytest.raises(ValueError, match="Strength="):
            core.sps_normals(uv, strength=strength)
    a0 = core.sps_normals(uv, angle_deg=0.0)[0]
    assert np.array_equal(a0, core.sps_normals(uv, angle_deg=360.0)[0])
    with pytest.raises(ValueError, match="samples=10"):
        core.sps_normals(uv, samples=10)


STROKE_FRAMES = [
    {"mode": "GLOBAL", "angle_deg": 36.0},
    {"mode": "LINEAR", "angle_deg": 0.0, "twist_deg": 90.0},
    {"mode": "LINEAR", "angle_deg": 20.0, "twist_deg": 300.0, "centre": (0.3, 0.5)},  # passes 90°
    {"mode": "LINEAR", "angle_deg": 50.0, "twist_deg": 1e-5},  # straight strokes below the threshold
    {"mode": "RADIAL", "angle_deg": 0.0},
    {"mode": "RADIAL", "angle_deg": 30.0, "centre": (0.4, 0.6)},  # spirals
    {"mode": "RADIAL", "angle_deg": 90.0},  # rays
    {"mode": "INPUT", "direction": (-1.0, 2.0)},
]


@pytest.mark.parametrize("frame", STROKE_FRAMES, ids=lambda f: f"{f['mode']}-{f.get('angle_deg', 0):g}")
def test_strokes_follow_the_brush_direction(frame):
    """The hashed cells' level lines (across = const) run along (cos φ, sin φ): the streaks
    turn with the normals. Central differences of ``across`` along the brush vanish (to
    float32 noise and h² curvature) while those across it do not."""
    uv = (np.random.default_rng(7).random((4000, 2)) * 0.9 + 0.05).astype(F32)
    c, s, _, _ = core.brush_frame(uv, repeat=1.0, **frame)
    keep = np.ones(len(uv), bool)
    if frame["mode"] == "LINEAR":
        keep = np.abs(c) > 0.05  # the clamp of ln|cos φ| (strokes along V squeeze together)
    if frame["mode"] == "RADIAL":  # the centre and the spiral's seam at θ = ±π
        du, dv = uv[:, 0] - frame.get("centre", (0.5, 0.5))[0], uv[:, 1] - frame.get("centre", (0.5, 0.5))[1]
        keep = (np.hypot(du, dv) > 0.05) & ((du > 0.01) | (np.abs(dv) > 0.01))
    step = 1e-3
    brush, normal = np.stack([c, s], -1), np.stack([-s, c], -1)

    def across(points):
        return core.brush_frame(points.astype(F32), repeat=1.0, **frame)[3].astype(np.float64)

    along_brush = across(uv + step * brush) - across(uv - step * brush)
    across_brush = across(uv + step * normal) - across(uv - step * normal)
    assert np.abs(across_brush[keep]).min() > 1e-3 * step  # strokes have a spacing
    ratio = np.abs(along_brush[keep]) / np.abs(across_brush[keep])
    assert keep.mean() > 0.8 and ratio.max() < 0.01, f"{frame}: strokes leave the brush by up to {ratio.max():.3g}"


def test_core_defaults_are_the_params():
    import inspect

    defaults = inspect.signature(core.sps_normals).parameters
    for arg, name in (("repeat", "Repeat"), ("stretch", "Stretch"), ("strength", "Strength"), ("diffuse_ratio", "Diffuse Ratio"),
                      ("anisotropy", "Anisotropy"), ("angle_deg", "Angle")):
        assert defaults[arg].default == sps.PARAMS[name].default, name
    assert inspect.signature(core.brush_frame).parameters["twist_deg"].default == sps.PARAMS["Twist"].default
    sine = inspect.signature(core.sine_mask).parameters
    for arg, name in (("frequency", "Sine Frequency"), ("amplitude", "Sine Amplitude"), ("width", "Sine Width"),
                      ("speed", "Sine Speed"), ("time", "Time")):
        assert sine[arg].default == sps.PARAMS[name].default, name


# golden: node group ------------------------------------------------------------------------
# (options, input values, numpy keyword arguments); each case is one plane in the same render
CASES = [
    ({"samples": 9}, {"Repeat": 20.0, "Stretch": 0.3, "Strength": 1.5, "Angle": 30.0},
     {"repeat": 20.0, "stretch": 0.3, "strength": 1.5, "angle_deg": 30.0}),
    ({"samples": 9, "direction": "RADIAL", "diffuse": "separate"},
     {"Repeat": 30.0, "Stretch": 0.5, "Strength": 2.0, "Angle": 10.0, "Centre": (0.3, 0.6, 0.0)},
     {"repeat": 30.0, "stretch": 0.5, "strength": 2.0, "angle_deg": 10.0, "mode": "RADIAL",
      "centre": (0.3, 0.6), "separate_diffuse": True}),
    ({"samples": 12, "direction": "INPUT", "mask": "input"},
     {"Repeat": 25.0, "Stretch": 0.2, "Strength": 1.0, "Direction": (-1.0, 2.0, 0.0), "Mask": 0.6,
      "Anisotropy": 0.9},
     {"repeat": 25.0, "stretch": 0.2, "strength": 1.0, "mode": "INPUT", "direction": (-1.0, 2.0),
      "mask": 0.6, "anisotropy": 0.9}),
    ({"samples": 9, "direction": "LINEAR", "mask": "sine"},
     {"Repeat": 15.0, "Stretch": 0.4, "Strength": 3.0, "Angle": 20.0, "Twist": 120.0,
      "Centre": (0.4, 0.5, 0.0), "Time": 0.5, "Sine Speed": 0.3, "Sine Width": 0.8},
     {"repeat": 15.0, "stretch": 0.4, "strength": 3.0, "angle_deg": 20.0, "mode": "LINEAR",
      "twist_deg": 120.0, "centre": (0.4, 0.5), "sine": {"time": 0.5, "speed": 0.3, "width": 0.8}}),
    ({"samples": 9, "direction": "RANDOM", "diffuse": "plain"}, {"Repeat": 13.7, "Stretch": 1.0},
     {"repeat": 13.7, "stretch": 1.0, "mode": "RANDOM"}),
]


def reference(case, uv):
    options, _, kwargs = case
    kwargs = dict(kwargs)
    sine = kwargs.pop("sine", None)
    if sine is not None:
        kwargs["mask"] = core.sine_mask(uv, **sine)
    frame = {k: kwargs[k] for k in ("mode", "angle_deg", "twist_deg", "centre", "direction") if k in kwargs}
    spec, diff = core.sps_normals(uv, samples=options["samples"], **kwargs)
    tie = near_tie(uv, repeat=kwargs["repeat"], stretch=kwargs["stretch"], **frame)
    if sine is not None:  # the mask's band edge is a branch too
        tie |= sine_tie(uv, **sine)
    return spec, diff, tie


def render_cases(cases, engine, size):
    """One render: case p is a unit plane at x = p − (len − 1)/2; returns the result."""
    count = len(cases)
    aovs = {}
    planes = plane_grid([f"Case{p}" for p in range(count)])
    for p, ((options, values, _), plane) in enumerate(zip(cases, planes)):
        _, tree, _ = render.emission_material(f"Case{p}", obj=plane)
        group = sps.ensure(options, name=f"SPS case {p}", sample_outputs=True)
        node = group_node(tree, group, values)
        for k in range(options["samples"]):
            render.aov_output(tree, node.outputs[f"Normal {k + 1}"], f"n{k}")
            aovs[f"n{k}"] = "COLOR"
            if options.get("diffuse", "shared") != "plain":
                render.aov_output(tree, node.outputs[f"Diffuse Normal {k + 1}"], f"d{k}")
                aovs[f"d{k}"] = "COLOR"
        aovs.update(frame_aovs(tree))
    return render.render(aovs=aovs, resolution=(size * count, size), engine=engine)


def check_cases(cases, result, size, tolerance, *, frame_from_render):
    uv = pixel_uv(size, size)
    differing = []
    for p, case in enumerate(cases):
        columns = slice(p * size, (p + 1) * size)
        if frame_from_render:
            t, n = result.aovs["t"][:, columns], result.aovs["nn"][:, columns]
        else:
            t, n = np.broadcast_to(F32([1, 0, 0]), uv.shape[:-1] + (3,)), np.broadcast_to(F32([0, 0, 1]), uv.shape[:-1] + (3,))
        spec, diff, tie = reference(case, uv)
        spec, diff = world(spec, t, n), world(diff, t, n)
        bad = np.zeros(uv.shape[:-1], bool)
        for k in range(case[0]["samples"]):
            bad |= compare_normals(result.aovs[f"n{k}"][:, columns], spec[:, :, k], tie,
                                   name=f"case {p} normal {k + 1}", tolerance=tolerance)
            if f"d{k}" in result.aovs and case[0].get("diffuse", "shared") != "plain":
                bad |= compare_normals(result.aovs[f"d{k}"][:, columns], diff[:, :, k], tie,
                                       name=f"case {p} diffuse normal {k + 1}", tolerance=tolerance)
        differing.append(bad)
    check_ties(differing, "node group normals")


def test_node_group_normals_match_numpy_in_cycles():
    size = 24
    result = render_cases(CASES, "cycles", size)
    check_cases(CASES, result, size, CYCLES_TOLERANCE, frame_from_render=True)


def test_mirrored_uvs_keep_the_brush_of_their_uvs():
    """U mirrored (u → 1 − u): the tangent points along −X and the UV map's sign is −1, so the
    bitangent must stay +V; an unsigned N × T would flip the micro-surface and the angle."""
    size = 24
    case = ({"samples": 3}, {"Repeat": 20.0, "Stretch": 0.3, "Strength": 1.5, "Angle": 30.0},
            {"repeat": 20.0, "stretch": 0.3, "strength": 1.5, "angle_deg": 30.0})
    plane = render.uv_plane(1.0, name="Mirrored")
    layer = plane.data.uv_layers[0]
    uv = np.zeros(len(layer.data) * 2, np.float32)
    layer.data.foreach_get("uv", uv)
    uv[0::2] = 1.0 - uv[0::2]
    layer.data.foreach_set("uv", uv)
    _, tree, _ = render.emission_material("Mirrored", obj=plane)
    node = group_node(tree, sps.ensure(case[0], name="mirrored", sample_outputs=True), case[1])
    aovs = frame_aovs(tree)
    for k in range(3):
        render.aov_output(tree, node.outputs[f"Normal {k + 1}"], f"n{k}")
        aovs[f"n{k}"] = "COLOR"
    render.camera_ortho(1.0)
    result = render.render(aovs=aovs, resolution=(size, size))
    assert result.aovs["t"][..., 0].max() < -0.99  # the tangent follows +U, i.e. −X
    pixel = pixel_uv(size, size)
    mirrored = np.stack([F32(1.0) - pixel[..., 0], pixel[..., 1]], -1).astype(F32)
    spec, _, tie = reference(case, mirrored)
    spec = world(spec, result.aovs["t"], result.aovs["nn"], sign=-1.0)
    bad = [compare_normals(result.aovs[f"n{k}"], spec[:, :, k], tie, name=f"mirrored normal {k + 1}",
                           tolerance=CYCLES_TOLERANCE) for k in range(3)]
    check_ties([np.logical_or.reduce(bad)], "mirrored normals")


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
def test_angle_0_brushes_around_blenders_cylinder_and_uv_sphere(shape):
    """Blender's cylinder and UV sphere run U around the Z axis (the Tangent node's UV mode
    then agrees with its radial Z mode), so Angle 0 strokes run around it: the grooves tilt
    the normals across the strokes, along Z (the streak of a lathe-brushed pot wall), and
    Angle 90 strokes run along the axis and tilt them around it."""
    if shape == "cylinder":
        bpy.ops.mesh.primitive_cylinder_add(vertices=64, radius=0.8, depth=1.6, rotation=(math.pi / 2, 0.0, 0.0))
    else:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=0.8, rotation=(math.pi / 2, 0.0, 0.0))
    obj = bpy.context.active_object
    obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
    _, tree, _ = render.emission_material(obj=obj)
    aovs = frame_aovs(tree)
    for angle in (0.0, 90.0):
        node = group_node(tree, sps.ensure(samples=9, name=f"around {angle}", sample_outputs=True),
                          {"Angle": angle, "Repeat": 200.0})
        for k in range(9):
            render.aov_output(tree, node.outputs[f"Normal {k + 1}"], f"a{int(angle)}n{k}")
            aovs[f"a{int(angle)}n{k}"] = "COLOR"
    render.camera_ortho(2.0, distance=5.0)  # the object's Z axis (now scene −Y) runs up the image
    result = render.render(aovs=aovs, resolution=(40, 40))
    t, n = result.aovs["t"].astype(np.float64), result.aovs["nn"].astype(np.float64)
    axis = np.array([0.0, -1.0, 0.0])
    inside = (result.alpha > 0.999) & (n[..., 2] > 0.3)  # away from the silhouette (and the poles)
    assert inside.sum() > 400
    assert np.abs(t[inside] @ axis).max() < 0.05  # U runs around the axis
    b = np.cross(n, t)
    tilt = {}
    for angle in (0, 90):
        d = np.stack([result.aovs[f"a{angle}n{k}"] - n for k in range(9)])
        tilt[angle] = (np.sqrt(np.mean(np.sum(d * t, -1)[:, inside] ** 2)),
                       np.sqrt(np.mean(np.sum(d * b, -1)[:, inside] ** 2)))
    around, along_axis = tilt[0]
    assert along_axis > 1.8 * around, tilt  # Angle 0: normals tilt along the axis
    around, along_axis = tilt[90]
    assert around > 1.8 * along_axis, tilt  # Angle 90: they tilt around it


@pytest.mark.eevee
def test_node_group_normals_match_numpy_in_eevee():
    # EEVEE compiles slowly on software GL: the smallest group that still runs every step
    # (all nine hashes, rotation, blend, frame) at N = 3.
    size = 16
    # A second plane: LINEAR strokes (GLSL's log in the stream function).
    cases = [({"samples": 3, "diffuse": "plain"}, {"Repeat": 20.0, "Stretch": 0.3, "Strength": 1.5, "Angle": 30.0},
              {"repeat": 20.0, "stretch": 0.3, "strength": 1.5, "angle_deg": 30.0}),
             ({"samples": 3, "diffuse": "plain", "direction": "LINEAR"},
              {"Repeat": 15.0, "Stretch": 0.4, "Strength": 1.5, "Angle": 20.0, "Twist": 120.0, "Centre": (0.4, 0.5, 0.0)},
              {"repeat": 15.0, "stretch": 0.4, "strength": 1.5, "angle_deg": 20.0, "mode": "LINEAR",
               "twist_deg": 120.0, "centre": (0.4, 0.5)})]
    result = render_cases(cases, "eevee", size)
    check_cases(cases, result, size, EEVEE_TOLERANCE, frame_from_render=False)


# golden: OSL -----------------------------------------------------------------------------------
@pytest.mark.parametrize("direction", ["RADIAL", "LINEAR"])
def test_osl_normals_match_numpy(direction):
    """Regions of one plane show sample k's specular (left half) or diffuse normal (right half).

    Cycles' OSL backend writes no AOVs, so the normal goes through Emission as n·0.5 + 0.5;
    the frame (tangent, normal) comes from an SVM render of the same plane.
    """
    values = {"Repeat": 20.0, "Stretch": 0.3, "Strength": 1.5, "Angle": 30.0, "Samples": 12,
              "Direction": direction, "Centre": (0.4, 0.45, 0.0), "Twist": 150.0, "SeparateDiffuse": 1,
              "UseSine": 1, "Time": 0.5, "SineSpeed": 0.3, "SineWidth": 0.8}
    kwargs = {"repeat": 20.0, "stretch": 0.3, "strength": 1.5, "angle_deg": 30.0, "mode": direction,
              "centre": (0.4, 0.45), "twist_deg": 150.0, "separate_diffuse": True}
    sine = {"time": 0.5, "speed": 0.3, "width": 0.8}
    columns, rows, cell = 6, 4, 8  # 3 columns × 4 rows of samples, twice (specular, diffuse)
    width, height = columns * cell, rows * cell
    plane = render.uv_plane((float(columns), float(rows)))
    _, tree, emission = render.emission_material(obj=plane)
    aovs = frame_aovs(tree)
    render.camera_ortho(float(columns))
    svm = render.render(aovs=aovs, resolution=(width, height))

    g = Graph(tree)
    uv = g.out(g.node("ShaderNodeUVMap"), "UV")
    tangent = g.node("ShaderNodeTangent", direction_type="UV_MAP")
    source = osl_support.osl_source("sps")
    region_u, region_v = g.floor(uv.x * float(columns)), g.floor(uv.y * float(rows))
    picked = g.combine(0.0, 0.0, 0.0)
    for k in range(12):
        node = osl_support.script_node(tree, source, name=f"sps {k}", text_name="sps.osl")
        tree.links.new(uv.socket, node.inputs["UV"])
        tree.links.new(tangent.outputs["Tangent"], node.inputs["Tangent"])
        for key, value in {**values, "SampleIndex": k}.items():
            node.inputs[key].default_value = value
        col, row = k % 3, k // 3
        for kind, output in ((0, "SampleNormal"), (1, "DiffuseSampleNormal")):
            here = g.math("COMPARE", region_u, float(col + 3 * kind), 0.1) * g.math("COMPARE", region_v, float(row), 0.1)
            picked = picked + g.scale(g.out(node, output), here)
    tree.links.new((g.scale(picked, 0.5) + 0.5).socket, emission.inputs["Color"])
    result = render.render(resolution=(width, height), osl=True)

    # numpy: the UV of the whole plane is 0..1; region (col, row) holds sample col + 3·row
    uv_all = pixel_uv(width, height)
    mask = core.sine_mask(uv_all, **sine)
    assert 0.1 < mask.mean() < 0.9  # both steered and plain pixels
    spec, diff = core.sps_normals(uv_all, samples=12, mask=mask, **kwargs)
    frame = {k: kwargs[k] for k in ("mode", "angle_deg", "centre", "twist_deg")}
    tie = near_tie(uv_all, repeat=20.0, stretch=0.3, function_error=OSL_FUNCTION_ERROR, **frame)
    tie |= sine_tie(uv_all, **sine)
    t, n = svm.aovs["t"], svm.aovs["nn"]
    spec, diff = world(spec, t, n), world(diff, t, n)
    expected = np.zeros((height, width, 3), F32)
    for k in range(12):
        col, row = k % 3, k // 3
        r0 = height - (row + 1) * cell  # v up, image rows down
        for kind, normals in ((0, spec), (1, diff)):
            c0 = (col + 3 * kind) * cell
            expected[r0:r0 + cell, c0:c0 + cell] = normals[r0:r0 + cell, c0:c0 + cell, k]
    decoded = (result.rgb.astype(np.float64) - 0.5) * 2.0
    check_ties([compare_normals(decoded, expected, tie, name="osl normals", tolerance=CYCLES_TOLERANCE)],
               "osl normals")


# leave out what is not used ---------------------------------------------------------------
def test_closures_and_optional_nodes_are_built_only_when_asked():
    for samples in (3, 9, 24):
        group = sps.ensure(samples=samples, name=f"N{samples}")
        counts = count_nodes(group)
        assert closures(group) == (samples, samples)
        assert counts.get("ShaderNodeEmission", 0) == 0 and counts.get("ShaderNodeTexEnvironment", 0) == 0
        assert counts["ShaderNodeGroup"] == 9 * math.ceil(samples / 9) + 2 * samples  # hashes + normals
        # hashes and normals sit in one patch group per copy: every edit of a tree costs in
        # proportion to its size, so the group's own tree stays small and N = 24 builds fast
        assert [n.bl_idname for n in group.nodes].count("ShaderNodeGroup") == math.ceil(samples / 9)
    plain = sps.ensure(samples=9, diffuse="plain", name="plain")
    assert closures(plain) == (1, 9)
    dots = lambda group: sum(n.bl_idname == "ShaderNodeVectorMath" and n.operation == "DOT_PRODUCT"
                             for n in group.nodes)
    for combine in ("scaled", "saturated"):  # one Lambert term on the plain normal, not N equal ones
        shared = sps.ensure(samples=9, mode="classic", combine=combine, name=f"classic shared {combine}")
        single = sps.ensure(samples=9, mode="classic", combine=combine, diffuse="plain", name=f"classic plain {combine}")
        assert dots(shared) - dots(single) == 9 - 1
        assert count_nodes(single)["ShaderNodeGroup"] == 9 + 9  # 9 hashes, 9 specular normals
    options = [{"samples": 3, "diffuse": "separate"}, {"samples": 6, "mode": "classic", "combine": "max"},
               {"samples": 9, "direction": "LINEAR", "mask": "sine"}, {"samples": 3, "direction": "RADIAL"},
               {"samples": 3, "direction": "RANDOM", "mask": "input"}]
    built = ["N3", "N9", "N24", "plain", "classic shared scaled", "classic plain scaled"]  # and these options
    for group in [*map(bpy.data.node_groups.get, built),
                  *(sps.ensure(o, name=f"used {k}") for k, o in enumerate(options))]:
        unused = [n.name for n in group.nodes if n.bl_idname != "NodeGroupOutput"
                  and not any(o.is_linked for o in n.outputs)]
        assert not unused, f"{group.name}: unconnected nodes {unused}"  # nothing built that nothing uses
    sine = count_nodes(sps.ensure(samples=3, mask="sine", name="sine"))
    plain = count_nodes(bpy.data.node_groups["N3"])
    assert sine["ShaderNodeMath"] > plain["ShaderNodeMath"] and "Time" not in [
        s.name for s in bpy.data.node_groups["N3"].interface.items_tree]
    classic = bpy.data.node_groups["classic shared scaled"]  # samples=9, mode="classic"
    assert closures(classic) == (0, 0) and count_nodes(classic)["ShaderNodeEmission"] == 1
    image = bpy.data.images.new("env", 8, 4, float_buffer=True)
    for environment, lookups in (("average", 1), ("per_normal", 9)):
        group = sps.ensure(samples=9, mode="classic", environment=environment, environment_image=image.name,
                           name=f"em {environment}")
        assert count_nodes(group)["ShaderNodeTexEnvironment"] == lookups
    with pytest.raises(ValueError, match="samples=25"):
        sps.ensure(samples=25)
    with pytest.raises(ValueError, match="environment='average': needs mode='classic'"):
        sps.ensure(environment="average")
    with pytest.raises(ValueError, match="direction='SPIRAL'"):
        sps.ensure(direction="SPIRAL")


# stability (issue item 8) ------------------------------------------------------------------
def lit_planes(materials, size=16, view_deg=0.0):
    count = len(materials)
    for plane, material in zip(plane_grid([f"P{p}" for p in range(count)], view_deg=view_deg), materials):
        plane.data.materials.append(material)
    render.sun((0.3, -0.4, -1.0), strength=3.0)
    render.world_color((0.0, 0.0, 0.0))
    return render.render(resolution=(size * count, size))


def sps_material(name, values=None, **options):
    plane = render.uv_plane(1.0, name=f"tmp {name}")
    material, node = sps.apply_material(plane, options, name=name, values=values)
    bpy.data.objects.remove(plane)
    return material


def isotropic_material(name, colour=(0.8, 0.8, 0.8), roughness=0.25, metallic=1.0, specular=0.5):
    """One Diffuse + one GGX Glossy on the plain normal, with the group's weights."""
    material, tree, emission = render.emission_material(name)
    tree.nodes.remove(emission)
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (*(c * (1 - metallic) * (1 - specular) for c in colour), 1.0)
    glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
    glossy.distribution = "GGX"
    white = specular * (1 - metallic)
    glossy.inputs["Color"].default_value = (*(c * metallic + white for c in colour), 1.0)
    glossy.inputs["Roughness"].default_value = roughness
    add = tree.nodes.new("ShaderNodeAddShader")
    tree.links.new(diffuse.outputs[0], add.inputs[0])
    tree.links.new(glossy.outputs[0], add.inputs[1])
    tree.links.new(add.outputs[0], output.inputs["Surface"])
    return material


def test_stability_strength_angle_and_huge_values():
    values = {"Repeat": 30.0, "Stretch": 0.2, "Strength": 2.0, "Metallic": 0.5}
    materials = [
        sps_material("zero", {**values, "Strength": 0.0}),
        isotropic_material("iso", metallic=0.5),
        sps_material("a0", {**values, "Angle": 0.0}),
        sps_material("a360", {**values, "Angle": 360.0}),
        sps_material("huge", {**values, "Strength": 1000.0}),
        sps_material("linked", values),
    ]
    # a linked Strength is not checked: the group clamps it to the parameter's range
    tree = materials[5].node_tree
    group = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup")
    linked = tree.nodes.new("ShaderNodeValue")
    linked.outputs[0].default_value = 1e30
    tree.links.new(linked.outputs[0], group.inputs["Strength"])
    result = lit_planes(materials)
    s = 16
    part = lambda p: result.rgb[:, p * s:(p + 1) * s]
    assert part(1).mean() > 0.05  # the scene is lit
    assert_image_close(part(0), part(1), name="strength 0 = isotropic", max_error=2e-6 * max(1.0, part(1).max()))
    assert np.array_equal(part(2), part(3)), "brush angle 0° and 360° differ"
    assert not np.allclose(part(2), part(1), atol=1e-3)  # SPS does change the look
    huge = part(4)
    assert nonfinite_pixels(huge) == (0, 0) and huge.mean() > 0.01
    assert np.array_equal(part(5), huge), "a linked Strength of 1e30 is not clamped to 1000"


def test_mesh_without_uvs_is_refused_and_still_shades():
    plane, iso = plane_grid(["NoUV", "Iso"])
    plane.data.uv_layers.remove(plane.data.uv_layers[0])
    with pytest.raises(ValueError, match="object 'NoUV': has no UV map"):
        sps.apply_material(plane)
    # the group itself on a UV-less mesh: finite, lit, never black
    group = sps.ensure(name="fallback")
    material, tree, emission = render.emission_material("fallback")
    tree.nodes.remove(emission)
    node = group_node(tree, group, {"Strength": 2.0, "Repeat": 30.0, "Metallic": 0.5})
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(node.outputs["Shader"], output.inputs["Surface"])
    plane.data.materials.append(material)
    iso.data.materials.append(isotropic_material("iso", metallic=0.5))
    render.sun((0.3, -0.4, -1.0), strength=3.0)
    render.world_color((0.0, 0.0, 0.0))
    result = render.render(resolution=(32, 16))
    left, right = result.rgb[:, :16], result.rgb[:, 16:]
    assert nonfinite_pixels(left) == (0, 0)
    assert left.min() > 0.2 * right.mean(), "the UV-less mesh renders black"


def test_grazing_views_are_nan_free():
    """Spheres seen through a perspective camera: the silhouette is all grazing angles."""
    materials = [sps_material("graze", {"Strength": 50.0, "Repeat": 40.0}),
                 sps_material("graze classic", {"Strength": 50.0, "Light Direction": (0.2, 0.3, 0.05)},
                              mode="classic", samples=3)]
    for p, material in enumerate(materials):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=0.5, location=(p - 0.5, 0, 0))
        sphere = bpy.context.active_object
        sphere.data.polygons.foreach_set("use_smooth", [True] * len(sphere.data.polygons))
        sphere.data.materials.append(material)
    render.camera_perspective(80.0, distance=4.0, fov_deg=35.0)
    render.sun((0.3, -0.4, -0.2), strength=3.0)
    render.world_color((0.05, 0.05, 0.05))
    result = render.render(resolution=(48, 24))
    assert nonfinite_pixels(result.combined) == (0, 0)
    covered = result.alpha > 0.5
    assert covered.mean() > 0.1 and result.rgb[covered].mean() > 0.01


# classic mode, presets ---------------------------------------------------------------------
def equirect_lookup(table, directions):
    """Cycles' equirectangular lookup (Linear, periodic) of ``table`` (H, W, 3), row 0 at the
    bottom, for world directions (..., 3): u = 0.5 − atan2(y, x)/2π, v = 0.5 + asin(z)/π."""
    d = np.asarray(directions, np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    height, width = table.shape[:2]
    x = (0.5 - np.arctan2(d[..., 1], d[..., 0]) / (2 * np.pi)) * width - 0.5
    y = (0.5 + np.arcsin(np.clip(d[..., 2], -1.0, 1.0)) / np.pi) * height - 0.5
    ix, iy = np.floor(x), np.floor(y)
    tx, ty = (x - ix)[..., None], (y - iy)[..., None]
    ix, iy = ix.astype(int) % width, iy.astype(int) % height
    nx, ny = (ix + 1) % width, (iy + 1) % height
    t = np.asarray(table, np.float64)
    return ((1 - ty) * ((1 - tx) * t[iy, ix] + tx * t[iy, nx]) + ty * ((1 - tx) * t[ny, ix] + tx * t[ny, nx]))


def test_classic_mode_and_environment_mapping_match_numpy():
    """Scaled, saturated, max, and Listing 10's EM on a gradient map: one lookup with the
    averaged normal and one per normal, each against numpy's lookup of the reflected views."""
    size = 24
    light = np.array([0.4, -0.3, 0.85], F32)
    light /= np.linalg.norm(light)
    uv = pixel_uv(size, size)
    # gradients in azimuth (R) and elevation (G, B), flat at the poles as a real sky is: near
    # the zenith a reflected view's azimuth and elevation are ill-conditioned in float32
    env_w, env_h = 32, 16
    col, row = np.meshgrid(np.arange(env_w) / env_w, np.arange(env_h) / env_h)
    pole_fade = np.sin(np.pi * (row + 0.5 / env_h))
    table = np.stack([0.1 + 0.8 * col * pole_fade, 0.1 + 0.8 * pole_fade, 0.3 + 0.4 * pole_fade**2], -1).astype(F32)
    image = bpy.data.images.new("gradient", env_w, env_h, float_buffer=True)
    image.pixels.foreach_set(np.concatenate([table, np.ones((env_h, env_w, 1), F32)], -1).ravel())
    values = {"Repeat": 20.0, "Stretch": 0.3, "Strength": 1.5, "Angle": 30.0, "Light Direction": tuple(light),
              "Shininess": 16.0, "Ambient": 0.1, "Color": (0.6, 0.5, 0.4, 1.0)}
    cases = [("scaled", {}), ("saturated", {}), ("max", {}),
             ("scaled", {"environment": "per_normal", "environment_image": image.name}),
             ("scaled", {"environment": "average", "environment_image": image.name}),
             ("scaled", {"diffuse": "plain"}), ("saturated", {"diffuse": "plain"})]
    materials = []
    for p, (combine, extra) in enumerate(cases):
        more = {"Environment Factor": 0.3} if "environment" in extra else {}
        materials.append(sps_material(f"classic {p}", {**values, **more}, mode="classic", combine=combine, **extra))
        aovs = frame_aovs(materials[-1].node_tree)  # near the pole the lookup sees the tangent's rounding
    for plane, material in zip(plane_grid([f"classic {p}" for p in range(len(cases))]), materials):
        plane.data.materials.append(material)
    result = render.render(aovs=aovs, resolution=(len(cases) * size, size))
    spec0, diff0 = core.sps_normals(uv, samples=9, repeat=20.0, stretch=0.3, strength=1.5, angle_deg=30.0)
    tie = near_tie(uv, repeat=20.0, stretch=0.3, angle_deg=30.0)
    view = np.broadcast_to(F32([0, 0, 1]), uv.shape[:-1] + (3,))

    def reflected(normals):  # the view reflected about each normal (..., N, 3)
        v = np.asarray(view, np.float64)[..., None, :]
        n = np.asarray(normals, np.float64)
        return 2.0 * np.sum(n * v, -1, keepdims=True) * n - v

    columns = lambda p: slice(p * size, (p + 1) * size)
    frames = [(result.aovs["t"][:, columns(p)], result.aovs["nn"][:, columns(p)]) for p in range(len(cases))]
    spec, diff = world(spec0, *frames[3]), world(diff0, *frames[3])
    lookups = {"per_normal": equirect_lookup(table, reflected(spec)).mean(-2),
               "average": None}
    spec4 = world(spec0, *frames[4])
    lookups["average"] = equirect_lookup(table, reflected(core.normalize(spec4.sum(-2))[..., None, :]))[..., 0, :]
    assert np.abs(lookups["per_normal"] - lookups["average"]).max() > 0.02  # the two EM versions differ
    assert lookups["per_normal"].std((0, 1)).min() > 0.01  # the map is not constant over the plane
    differing = []
    for p, (combine, extra) in enumerate(cases):
        env = ({"environment": lookups[extra["environment"]].astype(F32), "environment_factor": 0.3}
               if "environment" in extra else {})
        spec, diff = world(spec0, *frames[p]), world(diff0, *frames[p])
        if "diffuse" in extra:  # N Lambert terms on the plain normal
            diff = np.broadcast_to(frames[p][1][..., None, :], diff.shape)
        expected = core.classic_shading(spec, diff, light, view, colour=(0.6, 0.5, 0.4), ambient=0.1,
                                        shininess=16.0, combine=combine, **env)
        actual = result.rgb[:, p * size:(p + 1) * size]
        error = np.abs(actual - expected).max(-1)
        bad = error > 2e-4 * np.maximum(1.0, expected.max(-1))
        assert not (bad & ~tie).any(), f"classic {combine} {extra}: max error {error[~tie].max():.3g}"
        differing.append(bad)
        assert expected.max() > 0.3  # lit, with highlights
    check_ties(differing, "classic shading")


def test_apply_material_presets_and_sine_driver():
    plane = render.uv_plane(1.0, name="Pot")
    material, node = sps.apply_material(plane, preset="particles")
    assert node.node_tree.get("bumpkit_options") and '"RANDOM"' in node.node_tree["bumpkit_options"]
    assert node.inputs["Stretch"].default_value == pytest.approx(1.0)
    material, node = sps.apply_material(plane, name="Steered", mask="sine", samples=3)
    drivers = material.node_tree.animation_data.drivers
    assert len(drivers) == 1 and "frame" in drivers[0].driver.expression
    classic, node = sps.apply_material(plane, name="Classic", mode="classic", samples=3)
    sun = render.sun((0.3, -0.4, -1.0))
    sps.drive_light_direction(node, sun)
    bpy.context.scene.frame_set(1)
    evaluated = classic.evaluated_get(bpy.context.evaluated_depsgraph_get()).node_tree.nodes[node.name]
    towards = -np.array([0.3, -0.4, -1.0]) / np.linalg.norm([0.3, -0.4, -1.0])
    assert np.allclose(evaluated.inputs["Light Direction"].default_value, towards, atol=1e-5)
    with pytest.raises(ValueError, match="preset='glitter'"):
        sps.apply_material(plane, preset="glitter")
    with pytest.raises(ValueError, match="Strength=-1"):
        sps.apply_material(plane, values={"Strength": -1.0})


def test_classic_mode_lit_by_a_sun_and_a_point_light_matches_numpy():
    """Classic SPS driven by a light object: a sun gives one direction, a point light the
    direction from each shading point to the light. Each pixel against numpy's Listing 9/10
    lighting with the same per-pixel light vector."""
    size = 24
    sun_rays = np.array([-0.3, 0.4, -0.85])
    point_position = np.array([0.9, 0.2, 0.35])  # low over the right plane: L turns across it
    lights = [render.sun(tuple(sun_rays)), bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))]
    bpy.context.scene.collection.objects.link(lights[1])
    lights[1].location = tuple(point_position)
    values = {"Repeat": 20.0, "Stretch": 0.3, "Strength": 1.5, "Angle": 30.0, "Shininess": 16.0, "Ambient": 0.1,
              "Color": (0.6, 0.5, 0.4, 1.0)}
    planes = plane_grid([f"classic lit {p}" for p in range(len(lights))])
    for p, (light, plane) in enumerate(zip(lights, planes)):
        material, node = sps.apply_material(plane, name=f"classic lit {p}", mode="classic", values=values)
        sps.drive_light_direction(node, light)
        aovs = frame_aovs(material.node_tree)
    bpy.context.scene.frame_set(1)  # drivers evaluate on a frame change
    result = render.render(aovs=aovs, resolution=(2 * size, size))
    uv = pixel_uv(size, size)
    spec0, diff0 = core.sps_normals(uv, samples=9, repeat=20.0, stretch=0.3, strength=1.5, angle_deg=30.0)
    tie = near_tie(uv, repeat=20.0, stretch=0.3, angle_deg=30.0)
    view = np.broadcast_to(F32([0, 0, 1]), uv.shape[:-1] + (3,))
    position = np.concatenate([uv - F32(0.5) + F32([0.5, 0.0]), np.zeros(uv.shape[:-1] + (1,), F32)], -1)
    towards_point = point_position - position
    directions = [np.broadcast_to(-sun_rays / np.linalg.norm(sun_rays), uv.shape[:-1] + (3,)),
                  towards_point / np.linalg.norm(towards_point, axis=-1, keepdims=True)]
    differing = []
    for p, light in enumerate(directions):
        columns = slice(p * size, (p + 1) * size)
        frame = (result.aovs["t"][:, columns], result.aovs["nn"][:, columns])
        expected = core.classic_shading(world(spec0, *frame), world(diff0, *frame), light.astype(F32), view,
                                        colour=(0.6, 0.5, 0.4), ambient=0.1, shininess=16.0)
        error = np.abs(result.rgb[:, columns] - expected).max(-1)
        bad = error > 2e-4 * np.maximum(1.0, expected.max(-1))
        assert not (bad & ~tie).any(), f"{lights[p].name}: max error {error[~tie].max():.3g}"
        differing.append(bad)
    check_ties(differing, "classic shading lit by light objects")
    # the point light's direction really turns across the plane (a constant one would fail above)
    assert np.degrees(np.arccos(np.clip((directions[1][0, 0] * directions[1][-1, -1]).sum(), -1, 1))) > 60


def test_osl_and_node_shading_agree_and_reference_passes_add_up():
    """Lit shading, not only normals: the OSL closure sum equals the node group's at N = 24,
    for a metal and for Metallic 0.3 (so the diffuse lobes are compared too), and OSL at N = 27 equals the mean of three 9-normal passes (how the bench builds its
    references)."""
    from bumpkit.addon.bench import sps as bench

    obj = bench._scene("sphere")
    resolution = (24, 24)
    bench._nodes_material(obj, 24)
    group = next(n for n in obj.data.materials[0].node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    nodes = {}
    for metallic in (1.0, 0.3):  # at 0.3 the diffuse lobes carry about half the light
        group.inputs["Metallic"].default_value = metallic
        nodes[metallic] = bench._render(resolution).rgb
    node = bench._osl_material(obj, 24)
    for metallic, expected in nodes.items():
        node.inputs["Metallic"].default_value = metallic
        osl = bench._render(resolution, osl=True).rgb
        assert expected.max() > 0.5
        assert_image_close(osl, expected, name=f"osl vs nodes N=24 Metallic={metallic}",
                           max_error=1e-4 * expected.max())
    node.inputs["Metallic"].default_value = 1.0
    node.inputs["Samples"].default_value = 27
    full = bench._render(resolution, osl=True).rgb
    node.inputs["Samples"].default_value = 9
    passes = []
    for first in range(3):
        node.inputs["FirstCopy"].default_value = first
        passes.append(bench._render(resolution, osl=True).rgb)
    assert_image_close(full, sum(passes) / 3, name="osl passes", max_error=1e-5 * full.max())


def test_the_diffuse_lobes_sit_behind_a_mix_shader():
    """Cycles skips the nodes that feed only a zero-weight Mix Shader branch; the diffuse lobes
    (with their normals) sit behind one whose factor is 0 for a metal, so brushed metal does not
    compute them. The OSL tie above checks that Metallic 0.3 still shades them."""
    group = sps.ensure(name="Diffuse Behind Mix")
    diffuse = [n for n in group.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse"]
    assert len(diffuse) == 9
    for node in diffuse:
        frontier = [node]
        while frontier:  # every path to the group output passes a Mix Shader
            current = frontier.pop()
            assert current.bl_idname != "NodeGroupOutput", f"{node.name} reaches the output unmixed"
            if current.bl_idname != "ShaderNodeMixShader":
                frontier += [link.to_node for output in current.outputs for link in output.links]
