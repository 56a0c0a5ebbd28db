# SPDX-License-Identifier: GPL-3.0-or-later
"""Procedural brick: numpy reference, node group (Cycles, EEVEE) and OSL agree; the field's
properties (one colour per brick, unique ids, tiling, extreme input); Blender's Brick Texture."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.compat import new_material
from bumpkit.addon.core import brick as core
from bumpkit.addon.osl_support import osl_source, script_node
from bumpkit.node_groups.brick import PARAMS, ensure as brick_group, node as brick_node
from bumpkit.node_groups.graph import count_nodes
from imagetest import assert_image_close, nonfinite_pixels
from scenes import plane_grid

F = np.float32
HALF_ULP = 2.0**-11 + 2e-6  # EEVEE's half-float passes: one float16 ulp for values below 1

# Six parameter sets rendered side by side in one image (one material, parameters per object).
CASES = (
    dict(bricks_x=5, bricks_y=6, mortar=0.15, tilt=0.3, height_variance=0.2, bevel=0.01, color_variance=0.2, seed=3),
    dict(bricks_x=1, bricks_y=1, mortar=0.3, tilt=1.0, height_variance=1.0, mortar_depth=1.0, bevel=0.05),  # 1×1, tilt max
    dict(bricks_x=3.5, bricks_y=2.5, mortar=0.0, tilt=0.0, seed=-2),  # fractional, mortar 0 %, tilt 0
    dict(bricks_x=7, bricks_y=4, mortar=1.0),  # mortar 100 %
    dict(bricks_x=1000, bricks_y=1000, mortar=0.1, tilt=0.5, color_variance=0.5),  # extreme counts
    dict(bevel=0.02, seed=17),  # defaults otherwise
    dict(bricks_x=4, bricks_y=10, mortar=0.08, bevel=0.004, tilt=0.2, seed=5, equal_joints=True),  # equal joints
    dict(bricks_x=9, bricks_y=3, mortar=0.2, bevel=0.01, equal_joints=True),  # the head joint fills the cell
)
SIDE = 32  # pixels per case


def _attribute(tree, key):
    node = tree.nodes.new("ShaderNodeAttribute")
    node.attribute_type = "OBJECT"
    node.attribute_name = f"bk_{key}"
    return node.outputs["Fac"]


# parameters as four vector object attributes: EEVEE 4.2 reads no more than 8 object attributes
# per material (a ninth read as 0), so ten values travel as triples
PACKS = {"bk_a": ("bricks_x", "bricks_y", "mortar"), "bk_b": ("mortar_depth", "bevel", "height_variance"),
         "bk_c": ("tilt", "color_variance", "seed"), "bk_d": ("equal_joints",)}


def _packed_attributes(tree):
    """keyword → socket carrying the object's parameter."""
    sockets = {}
    for name, keys in PACKS.items():
        node = tree.nodes.new("ShaderNodeAttribute")
        node.attribute_type = "OBJECT"
        node.attribute_name = name
        separate = tree.nodes.new("ShaderNodeSeparateXYZ")
        tree.links.new(node.outputs["Vector"], separate.inputs[0])
        sockets.update({key: separate.outputs[index] for index, key in enumerate(keys)})
    return sockets


def _set_attributes(obj, case):
    for name, keys in PACKS.items():
        values = [float(case.get(key, core.DEFAULTS[key])) for key in keys]
        obj[name] = values + [0.0] * (3 - len(values))


def _case_scene(cases, *, osl=False):
    """One plane per case in a 3-wide grid, parameters as object attributes; returns the tree and the
    brick node (group node or OSL script node) and its output-name map."""
    columns = 3
    rows = -(-len(cases) // columns)
    material, tree, emission = render.emission_material("Brick cases")
    uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
    if osl:
        node = script_node(tree, osl_source("brick"), name="brick")
        tree.links.new(uv, node.inputs["UV"])
        names = {"Height": "Height", "Color": "Color", "ID": "ID", "Local UV": "LocalUV", "Mask": "Mask"}
        sockets = {p.name: p.name.replace(" ", "") for p in PARAMS}
    else:
        node = brick_node(tree, brick_group(), uv)
        names = {k: k for k in ("Height", "Color", "ID", "Local UV", "Mask")}
        sockets = {p.name: p.name for p in PARAMS}
    attributes = _packed_attributes(tree)
    for param in PARAMS:
        tree.links.new(attributes[param.keyword], node.inputs[sockets[param.name]])
    planes = plane_grid([f"case{index}" for index in range(len(cases))], columns=columns, material=material)
    for plane, case in zip(planes, cases):
        _set_attributes(plane, case)
    return tree, emission, uv, node, names, (columns * SIDE, rows * SIDE)


def _split(image, count, columns=3):
    """The SIDE × SIDE block of each case."""
    return [image[(i // columns) * SIDE:(i // columns + 1) * SIDE, (i % columns) * SIDE:(i % columns + 1) * SIDE]
            for i in range(count)]


def _packed_aovs(tree, node):
    """Two colour AOVs: "hmi" = (Height, Mask, id_lo), "luvh" = (Local U, Local V, id_hi), with
    id_hi = floor(ID / 1024) and id_lo = ID - 1024·id_hi, each exact in EEVEE's half floats.
    (Packing matters: EEVEE 4.2 compiled four value AOVs of this group in 20 s, two colour AOVs in 3.)"""
    def math(operation, a, b, c=None):
        n = tree.nodes.new("ShaderNodeMath")
        n.operation = operation
        for index, value in enumerate((a, b, c)):
            if value is None:
                continue
            if isinstance(value, float):
                n.inputs[index].default_value = value
            else:
                tree.links.new(value, n.inputs[index])
        return n.outputs[0]

    def combine(*sockets):
        n = tree.nodes.new("ShaderNodeCombineXYZ")
        for index, socket in enumerate(sockets):
            tree.links.new(socket, n.inputs[index])
        return n.outputs[0]

    brick_id = node.outputs["ID"]
    hi = math("FLOOR", math("MULTIPLY", brick_id, 1.0 / 1024.0), None)
    lo = math("MULTIPLY_ADD", hi, -1024.0, brick_id)
    local = tree.nodes.new("ShaderNodeSeparateXYZ")
    tree.links.new(node.outputs["Local UV"], local.inputs[0])
    render.aov_output(tree, combine(node.outputs["Height"], node.outputs["Mask"], lo), "hmi")
    render.aov_output(tree, combine(local.outputs[0], local.outputs[1], hi), "luvh")
    return {"hmi": "COLOR", "luvh": "COLOR"}


def _expected(uv_blocks, cases):
    return [core.brick_field(uv[..., 0], uv[..., 1], **case) for uv, case in zip(uv_blocks, cases)]


def _analytic_uv():
    u, v = core.pixel_centre_uv(SIDE, SIDE)
    return np.stack([u, v], -1)


def test_node_group_matches_reference(engine):
    tree, emission, uv, node, names, resolution = _case_scene(CASES)
    tree.links.new(node.outputs["Color"], emission.inputs["Color"])
    aovs = _packed_aovs(tree, node)
    if engine == "cycles":
        render.aov_output(tree, uv, "uv")
        aovs["uv"] = "COLOR"
    result = render.render(aovs=aovs, engine=engine, resolution=resolution)
    if engine == "cycles":
        # Cycles' SVM computes node by node in float32 like the reference: fed the UV Cycles
        # used, the reference is matched to an ulp or two (bit for bit with constant inputs)
        uv_blocks = [b[..., :2] for b in _split(result.aovs["uv"], len(CASES))]
        tolerance = 3e-7
    else:
        uv_blocks = [_analytic_uv()] * len(CASES)
        tolerance = HALF_ULP
    expected = _expected(uv_blocks, CASES)
    hmi, luvh = _split(result.aovs["hmi"], len(CASES)), _split(result.aovs["luvh"], len(CASES))
    colors = _split(result.combined[..., :3], len(CASES))
    for i, ref in enumerate(expected):
        name = f"brick-nodes-{engine}-case{i}"
        brick_id = luvh[i][..., 2] * 1024 + hmi[i][..., 2]
        assert_image_close(brick_id, ref["id"], name=name + "-id", max_error=0.0)
        assert_image_close(hmi[i][..., 1], ref["mask"], name=name + "-mask", max_error=0.0)
        assert_image_close(hmi[i][..., 0], ref["height"], name=name + "-height", max_error=tolerance)
        assert_image_close(luvh[i][..., :2], ref["local_uv"], name=name + "-luv", max_error=tolerance)
        assert_image_close(colors[i], ref["color"], name=name + "-color", max_error=tolerance)
    # the cases exercise what they claim
    assert expected[3]["mask"].max() == 0 and expected[2]["mask"].min() == 1
    assert np.unique(expected[4]["id"]).size > 900 and expected[4]["id"].max() > 9e5
    assert expected[1]["height"].min() == 0.0 and np.ptp(expected[1]["height"][expected[1]["mask"] == 1]) > 0.3


def test_height_only_group_gives_the_same_height():
    """The lean height source (no local UV of mortar pieces, no colour) matches the full group bit for bit."""
    tree, emission, uv, node, names, resolution = _case_scene(CASES)
    lean = tree.nodes.new("ShaderNodeGroup")
    lean.node_tree = brick_group("Bumpkit Brick Height", height_only=True)
    assert [s.name for s in lean.outputs] == ["Height"]
    for socket in lean.inputs:
        tree.links.new(node.inputs[socket.name].links[0].from_socket, socket)
    render.aov_output(tree, node.outputs["Height"], "full")
    render.aov_output(tree, lean.outputs["Height"], "lean")
    result = render.render(aovs={"full": "VALUE", "lean": "VALUE"}, resolution=resolution)
    assert np.array_equal(result.aovs["full"], result.aovs["lean"])
    assert count_nodes(lean.node_tree)["ShaderNodeMath"] < count_nodes(node.node_tree)["ShaderNodeMath"] - 10


def test_osl_matches_reference():
    """OSL in Cycles: AOVs stay empty under OSL, so each quantity is rendered as the emission."""
    images = {}
    for what in ("uv", "hidm", "local_uv", "color"):
        render.reset()
        tree, emission, uv, node, names, resolution = _case_scene(CASES, osl=True)
        if what == "uv":
            socket = uv
        elif what == "hidm":
            combine = tree.nodes.new("ShaderNodeCombineXYZ")
            for index, name in enumerate(("Height", "ID", "Mask")):
                tree.links.new(node.outputs[names[name]], combine.inputs[index])
            socket = combine.outputs[0]
        else:
            socket = node.outputs[names["Local UV" if what == "local_uv" else "Color"]]
        tree.links.new(socket, emission.inputs["Color"])
        images[what] = render.render(osl=True, resolution=resolution).combined[..., :3]
    uv_blocks = [b[..., :2] for b in _split(images["uv"], len(CASES))]
    for i, ref in enumerate(_expected(uv_blocks, CASES)):
        name = f"brick-osl-case{i}"
        hidm = _split(images["hidm"], len(CASES))[i]
        assert_image_close(hidm[..., 1], ref["id"], name=name + "-id", max_error=0.0)
        assert_image_close(hidm[..., 2], ref["mask"], name=name + "-mask", max_error=0.0)
        assert_image_close(hidm[..., 0], ref["height"], name=name + "-height", max_error=3e-7)
        assert_image_close(_split(images["local_uv"], len(CASES))[i][..., :2], ref["local_uv"],
                           name=name + "-luv", max_error=3e-7)
        assert_image_close(_split(images["color"], len(CASES))[i], ref["color"], name=name + "-color", max_error=3e-7)


def _mortar_runs(line):
    """Lengths (pixels) of the mortar runs (mask 0) that have brick on both sides in a 1-D mask."""
    edges = np.flatnonzero(np.diff(line.astype(int)))
    return [int(b - a) for a, b in zip(edges[:-1], edges[1:]) if line[a] == 1 and line[a + 1] == 0]


def test_equal_joints_have_one_width_in_scene_units():
    """A 2 × 2 unit plane with the brick's mask rendered at 250 pixels per unit: with Equal Joints
    the head joints (across a row) and the bed joints (between rows) are equally wide in scene
    units; without, the head joint is bricks_y / bricks_x = 2.5 times the bed joint."""
    widths = {}
    resolution, size = 500, 2.0
    for equal in (True, False):
        render.reset()
        material, tree, emission = render.emission_material("Joints")
        node = brick_node(tree, brick_group(bricks_x=4, bricks_y=10, mortar=0.2, equal_joints=equal))
        render.aov_output(tree, node.outputs["Mask"], "mask")
        render.uv_plane(size=size).data.materials.append(material)
        render.camera_ortho(scale=size)
        mask = render.render(aovs={"mask": "VALUE"}, resolution=(resolution, resolution)).aovs["mask"] > 0.5
        unit = size / resolution  # scene units per pixel
        head = [run for row in mask if row.mean() > 0.5 for run in _mortar_runs(row)]  # rows through bricks
        bed = [run for column in mask.T for run in _mortar_runs(column)]
        widths[equal] = (np.median(head) * unit, np.median(bed) * unit)
    head, bed = widths[True]
    assert abs(bed - 0.2 / 10 * size) <= 1.01 * unit and abs(head - bed) <= 1.01 * unit, widths
    head, bed = widths[False]
    assert abs(head / bed - 2.5) < 0.2, widths


# ------------------------------------------------------------------------------------------
# properties of the field (numpy reference; the renders above tie the backends to it)

def _dense(n=512):
    u, v = core.pixel_centre_uv(n, n)
    return u, v


def test_one_colour_and_one_height_plane_per_brick():
    u, v = _dense()
    field = core.brick_field(u, v, bricks_x=5, bricks_y=8, mortar=0.12, tilt=0.4, color_variance=0.3, seed=5)
    brick = field["mask"] == 1
    ids = field["id"][brick]
    for brick_id in np.unique(ids):
        colours = field["color"][brick][ids == brick_id]
        assert np.all(colours == colours[0]), brick_id
    # mortar has the mortar colour
    assert np.all(field["color"][~brick] == np.asarray(core.DEFAULTS["mortar_color"], F))
    # the top is a plane in local UV: height is linear in (lu, lv) per brick (no bevel here)
    for brick_id in np.unique(ids)[:10]:
        sel = ids == brick_id
        luv = field["local_uv"][brick][sel]
        design = np.column_stack([luv, np.ones(len(luv))])
        coeffs, residual, *_ = np.linalg.lstsq(design, field["height"][brick][sel], rcond=None)
        assert np.abs(design @ coeffs - field["height"][brick][sel]).max() < 1e-6


def test_ids_unique_and_stable_per_brick():
    cx, cy = 6, 10
    # every brick's centre (in unshifted cell coordinates) sampled once
    rows, cols = np.meshgrid(np.arange(cy), np.arange(cx), indexing="ij")
    shift = (rows % 2) * 0.5
    u = ((cols + 0.45 - shift) % cx) / cx
    v = (rows + 0.45) / cy
    field = core.brick_field(u, v, bricks_x=cx, bricks_y=cy, mortar=0.1)
    assert np.all(field["mask"] == 1)
    assert sorted(field["id"].ravel().tolist()) == list(range(cx * cy))
    # all points of a brick see one id, wherever in the brick (including the wrapped piece)
    for du in (-0.44, 0.0, 0.4):
        for dv in (-0.44, 0.4):
            moved = core.brick_field(((cols + 0.45 + du - shift) % cx) / cx, (rows + 0.45 + dv) / cy,
                                     bricks_x=cx, bricks_y=cy, mortar=0.1)
            assert np.array_equal(moved["id"], field["id"])


def test_seamless_tiling_for_integer_counts():
    """Across the tile border the field looks like across an inner joint, and a brick that
    crosses u = 1 is one brick (same id, continuous height) on both sides."""
    params = dict(bricks_x=5, bricks_y=6, mortar=0.15, tilt=0.3, bevel=0.01, seed=2)
    t = ((np.arange(256) + 0.5) / 256).astype(F)
    eps = F(2.0**-20)
    for axis, inner in ((0, 2 / 5), (1, 2 / 6)):
        def field(w):
            w = np.full_like(t, w)
            return core.brick_field(*((w, t) if axis == 0 else (t, w)), **params)
        border = field(F(1) - eps), field(eps)
        joint = field(F(inner) - eps), field(F(inner) + eps)
        for side in (0, 1):
            assert np.array_equal(border[side]["mask"], joint[side]["mask"])
            np.testing.assert_allclose(border[side]["local_uv"], joint[side]["local_uv"], atol=1e-4)
        across = (border[0]["mask"] == 1) & (border[1]["mask"] == 1)
        if axis == 0:  # the shifted rows have a brick across u = 1
            assert across.sum() > 80
            assert np.array_equal(border[0]["id"][across], border[1]["id"][across])
            assert np.abs(border[0]["height"] - border[1]["height"])[across].max() < 1e-4
            assert np.array_equal(border[0]["color"][across], border[1]["color"][across])
    # periodic: one tile over equals the tile (dyadic UVs, so u + 1 is exact)
    u, v = _dense(128)
    shifted = core.brick_field(u + 1, v - 2, **params)
    assert all(np.array_equal(x, shifted[k]) for k, x in core.brick_field(u, v, **params).items())


def test_odd_row_counts_stack_two_unshifted_rows_at_the_tile_border():
    """The documented limit of the running bond: rows alternate unshifted/shifted from v = 0, so
    with an odd bricks_y the last row (even index) and the first row of the next tile are both
    unshifted and their vertical joints line up across v = 1 (a stack bond for one joint); the
    field is still periodic and seamless (no cut brick). Even counts keep the bond everywhere."""
    t = ((np.arange(512) + 0.5) / 512).astype(F)
    eps = F(2.0**-20)
    for rows, stacked_at_border in ((3, True), (5, True), (4, False), (6, False)):
        params = dict(bricks_x=4, bricks_y=rows, mortar=0.1)
        def local_u(v):  # the position inside the cell along u: where the joints are
            return core.brick_cells(t, np.full_like(t, v), 4, rows)[0]
        below, above = local_u(F(1) - eps), local_u(eps)
        inner_below, inner_above = local_u(F(1 / rows) - eps), local_u(F(1 / rows) + eps)
        assert not np.allclose(inner_below, inner_above, atol=1e-3)  # inside: half-brick offset
        assert np.allclose(below, above, atol=1e-4) == stacked_at_border
        u, v = _dense(64)
        assert np.array_equal(core.brick_field(u, v, **params)["height"], core.brick_field(u, v + 1, **params)["height"])


def test_fractional_counts_cut_at_the_border_and_keep_unique_ids():
    u, v = _dense(700)
    field = core.brick_field(u, v, bricks_x=3.6, bricks_y=2.5, mortar=0.1)
    ids = np.unique(field["id"])
    assert ids.min() == 0 and ids.max() < 4 * 3  # columns 0..ceil(3.6)-1, rows 0..2
    # the row-1 piece that wrapped past u = 1 carries the id of that row's first brick
    row1 = field["id"][(v > 0.45) & (v < 0.75)].reshape(-1, 700)[0]
    assert row1[-1] == row1[0] == 4


def test_mortar_zero_and_full_tilt_zero_and_max():
    u, v = _dense(128)
    none = core.brick_field(u, v, mortar=0.0, tilt=0.0, height_variance=0.0)
    assert np.all(none["mask"] == 1) and np.all(none["height"] == 1)
    full = core.brick_field(u, v, mortar=1.0, mortar_depth=0.25)
    assert np.all(full["mask"] == 0) and np.all(full["height"] == 0.75)
    assert np.all(np.isfinite(full["local_uv"])) and full["local_uv"].min() >= 0 and full["local_uv"].max() <= 1
    steep = core.brick_field(u, v, tilt=1.0, height_variance=1.0, mortar_depth=1.0, bevel=0.5)
    for field in (none, full, steep):
        assert all(np.isfinite(a).all() for a in field.values())
        assert field["height"].min() >= 0 and field["height"].max() <= 1
    flat = core.brick_field(u, v, tilt=0.0, height_variance=0.0)
    assert np.all(flat["height"][flat["mask"] == 1] == 1)


@pytest.mark.parametrize("tilt", [1.0, 0.4])
def test_tilt_is_a_plane_whose_drop_across_the_brick_is_what_the_tilt_gives(tilt):
    """Each brick top is a plane in its local UV with slopes tilt·tx/2, tilt·ty/2 (tx, ty the
    brick's random values in -1..1), highest corner at 1, so the drop across the brick from its
    highest to its lowest corner is tilt·(|tx| + |ty|)/2 ≤ tilt."""
    u, v = _dense(256)
    field = core.brick_field(u, v, tilt=tilt, height_variance=0.0, mortar_depth=1.0, bevel=0.0)
    ids = np.unique(field["id"])
    _, tx, ty, _ = core.brick_random(ids, 0.0)
    drops = []
    for brick_id, sx, sy in zip(ids, tx, ty):
        on = (field["id"] == brick_id) & (field["mask"] == 1)
        lu, lv = field["local_uv"][on].T.astype(float)
        h = field["height"][on].astype(float)
        design = np.stack([np.ones_like(lu), lu, lv], -1)
        (c0, cu, cv), *_ = np.linalg.lstsq(design, h, rcond=None)
        assert np.abs(design @ (c0, cu, cv) - h).max() < 1e-6  # a plane
        assert abs(cu - tilt * sx / 2) < 1e-6 and abs(cv - tilt * sy / 2) < 1e-6
        corners = [c0 + cu * a + cv * b for a in (0, 1) for b in (0, 1)]
        assert abs(max(corners) - 1.0) < 1e-6  # the highest corner is the top surface
        drop = max(corners) - min(corners)
        assert abs(drop - tilt * (abs(sx) + abs(sy)) / 2) < 1e-6
        drops.append(drop)
    assert len(drops) == 32 and max(drops) <= tilt and max(drops) > 0.6 * tilt


def test_local_uv_of_mortar_pieces_follows_listing_5():
    # one cell of a 1×1 tile, mortar 0.2: brick 0..0.8, strip above (v ≥ 0.8), piece beside
    field = core.brick_field(np.array([0.4, 0.9, 0.5]), np.array([0.4, 0.4, 0.9]), bricks_x=1, bricks_y=1, mortar=0.2)
    np.testing.assert_allclose(field["local_uv"], [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], rtol=1e-6)
    assert field["mask"].tolist() == [1, 0, 0]


def test_bad_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match=r"mortar=1\.5: allowed is 0 to 1"):
        core.brick_field(np.zeros(1), np.zeros(1), mortar=1.5)
    with pytest.raises(ValueError, match=r"bricks_x=0: allowed is 1 to 10000"):
        brick_group(bricks_x=0)
    with pytest.raises(ValueError, match="bricks_y=nan"):
        core.brick_field(np.zeros(1), np.zeros(1), bricks_y=float("nan"))
    for value in ("4", None, (1, 2), [0.1, 0.2]):
        with pytest.raises(ValueError, match=r"tilt=.*: allowed is a number 0 to 1"):
            core.brick_field(np.zeros(1), np.zeros(1), tilt=value)
    with pytest.raises(ValueError, match=r"seed='x': allowed is a number"):
        brick_group(seed="x")
    with pytest.raises(ValueError, match=r"seed=2\.5: allowed is a whole number"):
        core.brick_field(np.zeros(1), np.zeros(1), seed=2.5)
    with pytest.raises(ValueError, match=r"equal_joints=0\.5: allowed are False and True"):
        brick_group(equal_joints=0.5)
    with pytest.raises(ValueError, match="brick_color"):
        brick_group(brick_color=(2, 0, 0))
    assert "Bumpkit Brick" not in bpy.data.node_groups  # nothing half-built


def test_group_reuse_rebuild_and_height_source_interface():
    group = brick_group(bricks_x=6)
    assert brick_group(bricks_x=6) == group
    inputs = [s for s in group.interface.items_tree if s.item_type == "SOCKET" and s.in_out == "INPUT"]
    outputs = [s for s in group.interface.items_tree if s.item_type == "SOCKET" and s.in_out == "OUTPUT"]
    assert (inputs[0].name, inputs[0].socket_type) == ("UV", "NodeSocketVector")
    assert (outputs[0].name, outputs[0].socket_type) == ("Height", "NodeSocketFloat")
    assert [s.name for s in outputs] == ["Height", "Color", "ID", "Local UV", "Mask"]
    assert next(s for s in inputs if s.name == "Bricks X").default_value == 6
    material = new_material("User")
    node = brick_node(material.node_tree, group)
    rebuilt = brick_group(bricks_x=7)
    assert rebuilt.name == "Bumpkit Brick" and node.node_tree == rebuilt and len(bpy.data.node_groups) == 1
    assert count_nodes(rebuilt)["ShaderNodeTexWhiteNoise"] == 2


def test_extreme_input_renders_finite_at_grazing_views():
    """Extreme parameters under perspective cameras down to 87° from the normal: no NaN, no inf."""
    cases = (dict(bricks_x=1000, bricks_y=1000, bevel=0.5, tilt=1.0, height_variance=1.0),
             dict(mortar=1.0, bevel=0.5), dict(mortar=0.0, bricks_x=1, bricks_y=1, tilt=1.0))
    tree, emission, uv, node, names, resolution = _case_scene(cases)
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    for index, name in enumerate(("Height", "ID", "Mask")):
        tree.links.new(node.outputs[name], combine.inputs[index])
    tree.links.new(combine.outputs[0], emission.inputs["Color"])
    render.aov_output(tree, node.outputs["Local UV"], "local_uv")
    render.aov_output(tree, node.outputs["Color"], "color")
    for view_deg in (80.0, 87.0):
        render.camera_perspective(view_deg, azimuth_deg=30.0, distance=3.0, fov_deg=60.0)
        result = render.render(aovs={"local_uv": "COLOR", "color": "COLOR"}, resolution=(48, 32))
        covered = result.alpha > 0
        assert covered.sum() > 20, covered.sum()
        for image in (result.combined, result.aovs["local_uv"], result.aovs["color"]):
            assert nonfinite_pixels(image) == (0, 0)
        assert result.combined[..., 0][covered].max() <= 1.0


# ------------------------------------------------------------------------------------------
# Blender's Brick Texture

BLENDER_CASES = (dict(bricks_x=4, bricks_y=8, mortar=0.125), dict(bricks_x=6, bricks_y=10, mortar=0.2),
                 dict(bricks_x=3, bricks_y=5, mortar=0.05))


def test_mask_agrees_with_blenders_brick_texture(engine):
    """Blender's texture space has cells of 1 × 1 (brick width = row height = 1) and mortar on both
    sides of a joint, its offset rows are the even ones: p = (u·cx + m + 0.5, v·cy + m) with
    mortar size m = mortar / 2, offset 0.5 every 2nd row, squash 1."""
    material, tree, emission = render.emission_material("Against Blender")
    uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
    ours = brick_node(tree, brick_group(), uv)
    theirs = tree.nodes.new("ShaderNodeTexBrick")
    theirs.offset, theirs.offset_frequency = 0.5, 2
    theirs.squash, theirs.squash_frequency = 1.0, 2
    theirs.inputs["Brick Width"].default_value = 1.0
    theirs.inputs["Row Height"].default_value = 1.0
    theirs.inputs["Scale"].default_value = 1.0
    theirs.inputs["Mortar Smooth"].default_value = 0.0
    # per-object parameters: counts and mortar into both textures
    cx, cy, mortar = (_attribute(tree, k) for k in ("bricks_x", "bricks_y", "mortar"))
    for socket, name in ((cx, "Bricks X"), (cy, "Bricks Y"), (mortar, "Mortar")):
        tree.links.new(socket, ours.inputs[name])
    half = tree.nodes.new("ShaderNodeMath")
    half.operation = "MULTIPLY"
    tree.links.new(mortar, half.inputs[0])
    half.inputs[1].default_value = 0.5
    tree.links.new(half.outputs[0], theirs.inputs["Mortar Size"])
    scale = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(cx, scale.inputs[0])
    tree.links.new(cy, scale.inputs[1])
    scale.inputs[2].default_value = 1.0
    offset = tree.nodes.new("ShaderNodeCombineXYZ")
    add = tree.nodes.new("ShaderNodeMath")
    add.operation = "ADD"
    tree.links.new(half.outputs[0], add.inputs[0])
    add.inputs[1].default_value = 0.5
    tree.links.new(add.outputs[0], offset.inputs[0])
    tree.links.new(half.outputs[0], offset.inputs[1])
    mapping = tree.nodes.new("ShaderNodeMapping")
    tree.links.new(uv, mapping.inputs["Vector"])
    tree.links.new(scale.outputs[0], mapping.inputs["Scale"])
    tree.links.new(offset.outputs[0], mapping.inputs["Location"])
    tree.links.new(mapping.outputs["Vector"], theirs.inputs["Vector"])
    render.aov_output(tree, ours.outputs["Mask"], "ours")
    render.aov_output(tree, theirs.outputs["Fac"], "mortar")
    planes = plane_grid([f"case{index}" for index in range(len(BLENDER_CASES))], material=material)
    for plane, case in zip(planes, BLENDER_CASES):
        for key, value in case.items():
            plane[f"bk_{key}"] = float(value)
    result = render.render(aovs={"ours": "VALUE", "mortar": "VALUE"}, engine=engine, resolution=(3 * 64, 64))
    ours_mask, blender_mask = result.aovs["ours"], 1.0 - result.aovs["mortar"]
    for index, case in enumerate(BLENDER_CASES):
        block = slice(index * 64, (index + 1) * 64)
        u, v = core.pixel_centre_uv(64, 64)
        expected = core.brick_field(u, v, **case)["mask"]
        assert_image_close(ours_mask[:, block], expected, name=f"brick-vs-blender-ours-{engine}-{index}", max_error=0)
        assert_image_close(blender_mask[:, block], ours_mask[:, block], name=f"brick-vs-blender-{engine}-{index}",
                           max_error=0)
        assert 0.05 < expected.mean() < 0.95
