# SPDX-License-Identifier: GPL-3.0-or-later
"""BumpPatterns without rendering: the format, the presets, the numpy reference against
closed forms (Listing 12, a sphere seen along a ray), and what the generators leave out."""

import copy
import json
import math

import numpy as np
import pytest

from bumpkit.addon import patterns_osl
from bumpkit.addon.core import patterns as P
from bumpkit.node_groups import patterns as NP
from bumpkit.node_groups.graph import count_nodes

pytestmark = pytest.mark.numpy  # no Blender file: see conftest

PRESETS = {"rivets": {"sphere"}, "perforated_sheet": {"hole_grid"}, "rounded_tiles": {"rounded_box"},
           "chain_mail": {"torus"}, "knurling": {"cylinder"}, "sine_and_holes": {"hole_grid", "sine_stripe"}}

SPHERE_CELL = {"name": "one sphere", "tiles": [1, 1], "depth": 0.5,
               "bodies": [{"type": "sphere", "position": [0.5, 0.5, -0.4], "radius": 0.4, "color": [1, 0, 0]}]}


def test_presets_cover_the_library_and_load():
    assert set(PRESETS) <= set(P.presets())
    for name, types in PRESETS.items():
        pattern = P.load(name)
        assert pattern["description"] and pattern["name"] == name
        parts = pattern["ornaments"] if pattern["kind"] == "2d" else pattern["bodies"]
        assert {p["type"] for p in parts} == types
        assert P.validate(pattern) == pattern  # idempotent


def test_dict_json_and_toml_are_the_same_pattern(tmp_path):
    spec = copy.deepcopy(SPHERE_CELL)
    (tmp_path / "p.json").write_text(json.dumps(spec))
    (tmp_path / "p.toml").write_text(
        'name = "one sphere"\ntiles = [1, 1]\ndepth = 0.5\n[[bodies]]\ntype = "sphere"\n'
        'position = [0.5, 0.5, -0.4]\nradius = 0.4\ncolor = [1, 0, 0]\n')
    from_dict = P.load(spec)
    assert P.load(tmp_path / "p.json") == from_dict == P.load(str(tmp_path / "p.toml"))
    assert from_dict["bodies"][0]["rotation"] == [0.0, 0.0, 0.0] and from_dict["reach"] == 1


def _mutate(path, value):
    spec = copy.deepcopy(SPHERE_CELL)
    target = spec
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return spec


@pytest.mark.parametrize("path, value, message", [
    (("kind",), "3d", r"kind='3d': allowed are 2d, raytraced"),
    (("depth",), 0, r"depth=0: allowed is > 0 and ≤ 4 cell units"),
    (("tiles",), [4], r"tiles=\[4\]: must be a list of 2 numbers"),
    (("reach",), 9, r"reach=9: allowed is a whole number 1 to 3"),
    (("bodies",), [], r"bodies=\[\]: must be a list of 1 to 64 bodies"),
    (("bodies", 0, "type"), "teapot", r"bodies\[0\].type='teapot': allowed are sphere, cylinder"),
    (("bodies", 0, "radius"), -1, r"bodies\[0\].radius=-1: allowed is > 0"),
    (("bodies", 0, "radius"), KeyError, r"bodies\[0\]: a sphere needs radius; 'radius' is missing"),
    (("bodies", 0, "radius"), float("nan"), r"bodies\[0\].radius=nan: must be a finite number"),
    (("bodies", 0, "colour"), [1, 0, 0], r"bodies\[0\]: unknown key 'colour'"),
    (("bodies", 0, "color"), [1, 0, 2], r"bodies\[0\].color\[2\]=2: allowed is ≥ 0 and ≤ 1"),
    (("bodies", 0, "position"), [0.5, 0.5, 0.1], r"bodies\[0\]: the body rises to z=0.5 above the surface"),
])
def test_bad_patterns_name_key_value_and_what_is_allowed(path, value, message):
    with pytest.raises(ValueError, match=message):
        P.validate(_mutate(path, value))


def test_bad_sources_and_2d_checks():
    with pytest.raises(ValueError, match=r"pattern='nope': not a .json/.toml file nor a preset; presets are .*rivets"):
        P.load("nope")
    with pytest.raises(ValueError, match=r"ornaments\[0\].inner_radius=0.4: allowed is ≤ outer_radius \(0.3\)"):
        P.validate({"kind": "2d", "ornaments": [{"type": "hole_grid", "outer_radius": 0.3, "inner_radius": 0.4}]})
    with pytest.raises(ValueError, match=r"bodies\[0\].radius=0.5: allowed is ≤ half the smallest edge \(0.1\)"):
        P.validate({"bodies": [{"type": "rounded_box", "size": [1, 1, 0.2], "radius": 0.5,
                                "position": [0.5, 0.5, -0.1]}]})


def test_hole_grid_follows_listing_12():
    """checkHole: a cone wall with normal normalize(−d, 0.5) (slope 2), a dark inner disc."""
    pattern = P.load("sine_and_holes")
    hole = pattern["ornaments"][0]
    count = hole["count"][0]
    # hole cell (2, 1), offsets from its centre in hole-cell units: wall, inner disc, outside
    centre = (np.array([2.5, 1.5]))
    offsets = np.array([[0.25, 0.0], [0.0, -0.3], [0.05, 0.05], [0.45, 0.0]])
    out = P.evaluate(pattern, (centre + offsets) / count)
    expected = np.array([-2.0, 0.0, 1.0]) / math.sqrt(5.0)
    assert out["normal"][0] == pytest.approx(expected)
    assert out["normal"][1] == pytest.approx(np.array([0.0, 2.0, 1.0]) / math.sqrt(5.0))
    assert out["id"][:3].tolist() == [1, 1, 1] and out["id"][3] == 0
    assert out["color"][2] == pytest.approx(hole["inner_color"]) and out["normal"][2] == pytest.approx([0, 0, 1])
    assert out["color"][3] == pytest.approx(pattern["base"]["color"])


def test_hole_grid_offset_moves_the_grid():
    """offset [du, dv] (UV units) moves every hole centre by it; the default is [0, 0]."""
    pattern = P.load("perforated_sheet")
    assert pattern["ornaments"][0]["offset"] == [0.0, 0.0]
    moved = copy.deepcopy(pattern)
    moved["ornaments"][0]["offset"] = [0.03, -0.02]
    uv = np.random.default_rng(7).random((2000, 2))
    here, there = P.evaluate(pattern, uv), P.evaluate(moved, uv + [0.03, -0.02])
    # compare away from the rims, where rounding of uv + offset may flip the outcome
    q = uv * 12.0 - np.floor(uv * 12.0) - 0.5
    r = np.hypot(q[:, 0], q[:, 1])
    safe = (np.abs(r - 0.4) > 1e-9) & (np.abs(r - 0.25) > 1e-9)
    assert safe.mean() > 0.99
    assert (here["id"] == there["id"])[safe].all() and 0.2 < here["id"].mean() < 0.9
    assert here["normal"][safe] == pytest.approx(there["normal"][safe], abs=1e-9)
    assert (P.evaluate(moved, uv)["id"] != here["id"]).mean() > 0.1  # it did move
    centre = np.array([[2.5, 1.5]]) / 12.0 + [0.03, -0.02]  # a hole centre: inner disc, flat
    out = P.evaluate(moved, centre)
    assert out["normal"][0] == pytest.approx([0.0, 0.0, 1.0]) and out["color"][0] == pytest.approx([0.02] * 3)
    with pytest.raises(ValueError, match=r"ornaments\[0\].offset\[1\]=2000: allowed is ≥ -1000 and ≤ 1000 UV units"):
        P.validate({"kind": "2d", "ornaments": [{"type": "hole_grid", "offset": [0, 2000]}]})


def test_sine_stripe_normal_and_z_order():
    """checkSine: a flat stripe tilts its normal along v by asin(height·dst/half); with a slope
    the tilt is across the curve; the higher z draws over the hole grid."""
    flat = {"kind": "2d", "ornaments": [{"type": "sine_stripe", "amplitude": 0.0, "width": 0.2, "height": 0.5,
                                          "offset": 0.5}]}
    out = P.evaluate(flat, [[0.3, 0.55], [0.3, 0.45], [0.3, 0.61]])
    assert out["normal"][0] == pytest.approx([0.0, 0.25, math.sqrt(1 - 0.25**2)])
    assert out["normal"][1] == pytest.approx([0.0, -0.25, math.sqrt(1 - 0.25**2)])
    assert out["id"].tolist() == [1, 1, 0]
    wavy = P.load("sine_and_holes")
    stripe = wavy["ornaments"][1]
    u = 0.1
    centre = stripe["offset"] + stripe["amplitude"] * math.sin(2 * math.pi * stripe["frequency"] * u)
    slope = stripe["amplitude"] * 2 * math.pi * stripe["frequency"] * math.cos(2 * math.pi * stripe["frequency"] * u)
    out = P.evaluate(wavy, [[u, centre + 0.03]])
    tilt = stripe["height"] * 0.03 / (stripe["width"] / 2)
    across = np.array([-slope, 1.0]) / math.hypot(slope, 1.0)
    assert out["normal"][0] == pytest.approx([tilt * across[0], tilt * across[1], math.sqrt(1 - tilt**2)])
    assert out["id"][0] == 2  # the stripe (z = 1) over the hole grid (z = 0)
    # where the stripe crosses a hole, the z-order decides
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 200), np.linspace(0, 1, 200)), -1).reshape(-1, 2)
    both = P.hole_grid(grid, wavy["ornaments"][0])[0] & P.sine_stripe(grid, stripe)[0]
    assert both.sum() > 10
    swapped = copy.deepcopy(wavy)
    swapped["ornaments"][0]["z"], swapped["ornaments"][1]["z"] = 2, 1
    assert (P.evaluate(wavy, grid[both])["id"] == 2).all()
    assert (P.evaluate(swapped, grid[both])["id"] == 1).all()
    # time moves the stripe by speed·time waves: at t = 1 s, u = 0.3 looks like u = 0.55 at rest
    moving = copy.deepcopy(flat)
    moving["ornaments"][0].update(amplitude=0.2, speed=0.5)
    v = 0.5 + 0.2 * math.sin(2 * math.pi * 1.1) + 0.02
    at_rest = {**moving, "ornaments": [{**moving["ornaments"][0], "speed": 0.0}]}
    later = P.evaluate(moving, [[0.3, v]], time=1.0)
    assert later["id"][0] == 1 and P.evaluate(moving, [[0.3, v]], time=0.0)["id"][0] == 0
    assert later["normal"] == pytest.approx(P.evaluate(at_rest, [[0.55, v]])["normal"])


def test_raytraced_hit_equals_the_closed_form_ray_sphere_hit():
    """A ray from (u, v, 0) along −V hits the sphere where the closed form says, with its normal."""
    pattern = P.load(SPHERE_CELL)
    rng = np.random.default_rng(5)
    uv = rng.uniform(0.3, 0.7, (200, 2))  # rays that stay in their cell
    view = P.view_vector(40.0, 70.0)
    out = P.evaluate(pattern, uv, view)
    centre, radius = np.array([0.5, 0.5, -0.4]), 0.4
    o = np.concatenate([uv, np.zeros((200, 1))], 1) - centre
    d = -view
    b = o @ d
    disc = b * b - ((o * o).sum(1) - radius**2)
    t = -b - np.sqrt(np.maximum(disc, 0))
    hit = (disc >= 0) & (o[:, 2] + t * d[2] + centre[2] >= -0.5)  # above the base plane
    assert (out["id"] == 1).tolist() == hit.tolist()
    p = o[hit] + t[hit, None] * d
    assert out["normal"][hit] == pytest.approx(p / radius, abs=1e-12)
    assert out["depth"][hit] == pytest.approx(-(p[:, 2] + centre[2]), abs=1e-12)
    # a miss sees the base plane 0.5 below, displaced by the parallax of the view
    assert out["depth"][~hit] == pytest.approx(0.5) and (out["id"][~hit] == 0).all()


def test_bodies_cross_cell_borders_and_shadow_rays():
    spec = {"tiles": [1, 1], "depth": 0.3,
            "bodies": [{"type": "sphere", "position": [0.95, 0.5, -0.3], "radius": 0.3}]}
    out = P.evaluate(spec, [[0.1, 0.5]], (0, 0, 1))  # 0.15 left of the neighbour cell's sphere
    assert out["id"][0] == 1 and out["normal"][0][0] == pytest.approx(0.15 / 0.3)  # the left neighbour's
    rivets = P.load("rivets")
    left, right, top = [(0.5 - 0.33) / 4, 0.5 / 4], [(0.5 + 0.33) / 4, 0.5 / 4], [0.5 / 4, 0.5 / 4]
    out = P.evaluate(rivets, [left, right, top], (0, 0, 1), light=(0.8, 0.0, 0.6))
    assert out["shadow"].tolist() == [0.0, 1.0, 1.0]  # behind the dome from the light: shadowed
    low = P.evaluate(rivets, [top], (0, 0, 1), light=(1.0, 0.0, -0.1))
    assert low["shadow"][0] == 0.0  # light below the horizon


def test_silhouette_mode_makes_misses_transparent():
    spec = {**SPHERE_CELL, "silhouette": True}
    out = P.evaluate(spec, [[0.5, 0.5], [0.02, 0.02]], (0, 0, 1))
    assert out["alpha"].tolist() == [1.0, 0.0] and out["id"].tolist() == [1.0, 0.0]
    assert out["color"][1] == pytest.approx([0, 0, 0])


def test_generated_osl_holds_only_what_the_pattern_uses():
    rivets = patterns_osl.generate("rivets")
    assert "bk_sphere" in rivets and "bk_torus" not in rivets and "bk_cone" not in rivets
    assert "bk_hole_grid" not in rivets and "Light" not in rivets and "Shadow = 0.0" not in rivets
    shadowed = patterns_osl.generate("rivets", shadows=True)
    assert "vector Light" in shadowed and "bk_trace(so, lt" in shadowed
    chain = patterns_osl.generate("chain_mail")
    assert "bk_torus" in chain and "bk_cylinder" in chain and "bk_sphere" not in chain  # bounding cylinder
    plate = patterns_osl.generate("sine_and_holes")
    assert "bk_hole_grid" in plate and "bk_sine_stripe" in plate and "bk_trace" not in plate
    assert "float Time" not in plate and "BK_INF" not in plate
    assert patterns_osl.used_sections(P.load("rounded_tiles")) == ["quadratic", "sphere", "cylinder", "box",
                                                                      "rounded_box"]
    with pytest.raises(ValueError, match="shadows=True: 2D patterns"):
        patterns_osl.generate("perforated_sheet", shadows=True)


@pytest.mark.blender
def test_node_group_builds_only_what_options_need():
    plain = count_nodes(NP.ensure("rivets", name="a"))
    shadowed = count_nodes(NP.ensure("rivets", shadows=True, name="b"))
    assert sum(shadowed.values()) > sum(plain.values())
    # one group node reads the tangent sign; the others intersect a body in a cell
    assert shadowed["ShaderNodeGroup"] - 1 == 2 * (plain["ShaderNodeGroup"] - 1) == 8  # 2 × 2 cells, ×2 with shadows
    knurl = count_nodes(NP.ensure("knurling", name="c"))
    assert knurl["ShaderNodeGroup"] - 1 == 9 * 2  # bodies leave their cell: 3 × 3 cells × 2 cylinders
    plate = count_nodes(NP.ensure("sine_and_holes", name="d"))
    assert plate["ShaderNodeGroup"] == 1 and plate["ShaderNodeMath"] < 80
    group = NP.ensure("rivets", name="a")
    assert NP.ensure("rivets", name="a") == group and "Light" not in group.interface.items_tree
    with pytest.raises(ValueError, match=r"bodies\[0\].type='torus': the node group supports sphere, cylinder"):
        NP.ensure("chain_mail")
    far = {**P.load("rivets"), "reach": 2}  # the node group unrolls reach 1 only
    with pytest.raises(ValueError, match=r"reach=2: the node group tests the 3 × 3 cells .* use the OSL backend"):
        NP.ensure(far)
    source = patterns_osl.generate(far)  # OSL follows the reach
    assert "for (int j = -2; j <= 2; j++)" in source and "for (int i = -2; i <= 2; i++)" in source


def test_bench_counts_nonfinite_pixels_and_keeps_its_other_metrics_finite():
    from bumpkit.addon.bench import patterns as B
    from bumpkit.addon.bench import row

    image = {"Normal": np.zeros((4, 5, 3)), "Color": np.ones((4, 5, 3)), "ID": np.zeros((4, 5))}
    assert B.nonfinite_pixels(image) == 0
    image["Normal"][0, 0, 1] = np.nan
    image["Color"][1, 2, 0] = np.inf
    image["ID"][0, 0] = np.nan  # the same pixel as the normal: counted once
    image["ID"][3, 4] = -np.inf
    assert B.nonfinite_pixels(image) == 3
    # a render with a NaN normal and an inf colour inside the body, against a clean truth
    truth = {"ID": np.ones((4, 5)), "Normal": np.tile([0.0, 0.6, 0.8], (4, 5, 1)), "Color": np.full((4, 5, 3), 0.5)}
    render = {name: pixels.copy() for name, pixels in truth.items()}
    render["Normal"][0, 0] = np.nan
    render["Color"][1, 2] = np.inf
    metrics = B.compare(render, truth)
    assert metrics["nan_pixels"] == 2
    assert metrics["mask_iou"] == 1.0 and metrics["body_pixels"] == 20
    assert metrics["normal_error_deg_p95"] == metrics["color_rel_rmse"] == 0.0  # the other pixels match
    assert row("osl", "rivets", {}, metrics, 1.0)["metrics"]["nan_pixels"] == 2  # a row takes them


def test_pattern_command_lists_checks_and_writes_osl(tmp_path, capsys):
    from bumpkit.addon import cli

    assert cli.main(["pattern"]) == 0
    assert "chain_mail" in capsys.readouterr().out
    out = tmp_path / "rivets.osl"
    assert cli.main(["pattern", "rivets", "--osl", str(out), "--shadows"]) == 0
    assert out.read_text() == patterns_osl.generate("rivets", shadows=True)
    assert cli.main(["pattern", "rivets", "--osl", str(out)]) == 2  # exists, no --overwrite
    bad = tmp_path / "bad.json"
    bad.write_text('{"bodies": [{"type": "sphere", "radius": -1}]}')
    assert cli.main(["pattern", str(bad)]) == 2
    assert "bodies[0].radius=-1" in capsys.readouterr().err
