# SPDX-License-Identifier: GPL-3.0-or-later
"""Golden tests of the height-field normals: node group (Cycles, EEVEE) and OSL against numpy.

Exact mode: each pixel centre of an orthographic UV plane sits on a texel centre of the
height image (same size), so neighbours at ±1 texel read exact texel values (Closest).
"""

import math
import re

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import exr, osl_support
from bumpkit.addon.compat import new_material
from bumpkit.addon.core import normals
from bumpkit.node_groups import normals as nodes
from bumpkit.node_groups.graph import Graph, add_socket, count_nodes, ensure_group
from scenes import plane_grid

SIZE = 16
STRENGTH = 0.1  # UV units: h = 1 stands 1.6 texels tall
TEXEL = (1 / SIZE, 1 / SIZE)
F16_ULP = 2.0**-11  # one float16 ulp for values in 0.5..1: EEVEE keeps passes in half floats


def height_image_array(size=SIZE):
    """Smooth waves, a raised block with hard edges and a one-texel spike; multiples of 1/1024
    (exact in float16, so EEVEE's textures hold them exactly). Row 0 at the top."""
    row, col = np.mgrid[0:size, 0:size]
    u, v = (col + 0.5) / size, 1 - (row + 0.5) / size
    h = 0.5 + 0.25 * np.sin(4 * np.pi * u) * np.cos(2 * np.pi * v)
    h[2:6, 8:13] = 0.95
    h[11, 3] = 1.0
    return (np.round(h * 1024) / 1024).astype(np.float32)


def blender_image(h, name="Height"):
    rows, cols = h.shape
    image = bpy.data.images.new(name, cols, rows, float_buffer=True, alpha=False)
    image.colorspace_settings.name = "Non-Color"
    rgba = np.ones((rows, cols, 4), np.float32)
    rgba[..., :3] = h[..., None]
    image.pixels.foreach_set(rgba[::-1].ravel())  # Blender rows start at the bottom
    return image


def wave(uv_x, uv_y):
    """The procedural height of the tests, written once for numpy (float32) and for nodes."""
    return 0.5 + 0.3 * np.sin(uv_x * 9.0) * np.cos(uv_y * 7.0)


def procedural_height_group():
    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
        g = Graph(tree)
        uv = g.input("UV")
        g.output("Height", g.math("SINE", uv.x * 9.0) * g.math("COSINE", uv.y * 7.0) * 0.3 + 0.5)

    return ensure_group("Test wave height", {}, build)


def wave_numpy(uv):
    uv = np.asarray(uv, np.float32)
    s = np.sin(uv[..., 0] * np.float32(9.0), dtype=np.float32)
    c = np.cos(uv[..., 1] * np.float32(7.0), dtype=np.float32)
    return s * c * np.float32(0.3) + np.float32(0.5)


def pixel_uv(width, height):
    u = (np.arange(width) + 0.5) / width
    v = ((np.arange(height) + 0.5) / height)[::-1]
    return np.stack(np.broadcast_arrays(u[None, :], v[:, None]), -1).astype(np.float32)


def group_node(tree, group, uv, **inputs):
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    tree.links.new(uv, node.inputs["UV"])
    for name, value in inputs.items():
        node.inputs[name].default_value = value
    return node


def check_normals(got, expected, name, engine):
    """Angle ≤ 0.05° everywhere and unit length; in EEVEE also each component within a half ulp."""
    assert np.isfinite(got).all(), f"{name}: non-finite pixels"
    angle = normals.angle_deg(got, expected)
    assert np.nanmax(angle) <= 0.05 and not np.isnan(angle).any(), f"{name}: max angle {np.nanmax(angle):.3g}°"
    if engine == "cycles":
        assert np.nanmax(angle) <= 1e-3, f"{name}: Cycles is exact, max angle {np.nanmax(angle):.3g}°"
        assert np.allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-6)
    else:
        assert np.abs(got - expected).max() <= F16_ULP, f"{name}: {np.abs(got - expected).max():.3g}"
    return angle


def test_node_schemes_and_group_match_numpy(engine):
    """One render: the five schemes built inline (edges clamp), the node group "Bumpkit Normal
    from Height" around an image source (wrapping) and around a procedural source."""
    h = height_image_array()
    image = blender_image(h)
    plane = render.uv_plane(size=2.0)
    _, tree, _ = render.emission_material(obj=plane)
    g = Graph(tree)
    uv = g.out(g.node("ShaderNodeTexCoord"), "UV")
    aovs = {}
    for scheme in normals.SCHEMES:
        def sample(q):
            return g.image(image, q, interpolation="Closest", extension="EXTEND").x

        normal = nodes.normal_from_height(g, sample, uv, scheme=scheme, texel=TEXEL, strength=STRENGTH)
        render.aov_output(tree, normal.socket, f"n{scheme}")
        aovs[f"n{scheme}"] = "COLOR"
    wrapped = nodes.ensure(nodes.image_height_group(image, extension="REPEAT"), scheme=8)
    node = group_node(tree, wrapped, uv.socket, **{"Strength": STRENGTH, "Texel U": TEXEL[0], "Texel V": TEXEL[1]})
    render.aov_output(tree, node.outputs["Normal"], "wrapped8")
    wave_group = nodes.ensure(procedural_height_group(), scheme="sobel", name="Wave normal")
    node = group_node(tree, wave_group, uv.socket, **{"Strength": 0.04, "Texel U": 0.01, "Texel V": 0.02})
    render.aov_output(tree, node.outputs["Normal"], "wave")
    aovs.update(wrapped8="COLOR", wave="COLOR")
    render.camera_ortho(scale=2.0)
    result = render.render(aovs=aovs, resolution=(SIZE, SIZE), engine=engine)

    for scheme in normals.SCHEMES:
        expected = normals.normal_map(h, scheme=scheme, strength=STRENGTH, texel_size=TEXEL)
        check_normals(result.aovs[f"n{scheme}"], expected, f"nodes {scheme} {engine}", engine)
    expected = normals.normal_map(h, scheme=8, strength=STRENGTH, texel_size=TEXEL, wrap=True)
    check_normals(result.aovs["wrapped8"], expected, f"group wrapped {engine}", engine)
    expected = normals.normal_at(wave_numpy, pixel_uv(SIZE, SIZE), scheme="sobel", texel=(0.01, 0.02), strength=0.04)
    check_normals(result.aovs["wave"], expected, f"group procedural {engine}", engine)
    # the field is not trivial: the schemes disagree with each other by degrees at the block
    spread = normals.angle_deg(result.aovs["n2"], result.aovs["n8"])
    assert spread.max() > 5.0


OSL_WAVE = """
#include "normals.h"
float wave(point uv) { return 0.5 + 0.3 * sin(uv[0] * 9.0) * cos(uv[1] * 7.0); }
shader wave_normal(point UV = 0, string Scheme = "4", float Strength = 0.04, float TexelU = 0.01,
                   float TexelV = 0.02, output vector Normal = 0)
{
    BUMPKIT_NORMAL_FROM_HEIGHT(Normal, wave, UV, Scheme, TexelU, TexelV, Strength);
}
"""


def osl_planes(cases, size):
    """One plane per case side by side (OSL writes no AOVs, so each case is an emission colour).

    A case is ``make(tree)`` → a script node with "UV" input and "Normal" output.
    """
    count = len(cases)
    planes = plane_grid([f"Plane{index}" for index in range(count)], size=2.0)
    for index, (plane, make) in enumerate(zip(planes, cases)):
        _, tree, emission = render.emission_material(f"Case{index}", obj=plane)
        node = make(tree)
        tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], node.inputs["UV"])
        tree.links.new(node.outputs["Normal"], emission.inputs["Color"])
    result = render.render(resolution=(size * count, size), osl=True)
    return [result.rgb[:, i * size:(i + 1) * size] for i in range(count)]


def image_case(path, **options):
    return lambda tree: nodes.osl_normal_node(tree, path, **options)


def wave_case(scheme):
    def make(tree):
        source = OSL_WAVE.replace('#include "normals.h"', (osl_support.OSL_DIR / "normals.h").read_text())
        node = osl_support.script_node(tree, source, name="Wave normal")
        node.inputs["Scheme"].default_value = scheme
        return node
    return make


def test_osl_matches_numpy(tmp_path):
    h = height_image_array()
    path = tmp_path / "height.exr"
    exr.write_exr(path, {"Y": h})
    options = dict(strength=STRENGTH, texel=TEXEL)
    cases = [image_case(path, scheme=s, **options) for s in normals.SCHEMES]
    cases += [image_case(path, scheme=4, wrap=True, **options), wave_case("8")]
    images = osl_planes(cases, SIZE)

    for scheme, got in zip(normals.SCHEMES, images):
        expected = normals.normal_map(h, scheme=scheme, strength=STRENGTH, texel_size=TEXEL)
        check_normals(got, expected, f"osl {scheme}", "cycles")
    expected = normals.normal_map(h, scheme=4, strength=STRENGTH, texel_size=TEXEL, wrap=True)
    check_normals(images[5], expected, "osl wrapped", "cycles")
    expected = normals.normal_at(wave_numpy, pixel_uv(SIZE, SIZE), scheme=8, texel=(0.01, 0.02), strength=0.04)
    check_normals(images[6], expected, "osl procedural", "cycles")


EXTREMES = [  # (strength, texel): zero and huge strength, tiny and huge texel sizes
    (0.0, (1 / 8, 1 / 8)), (1e6, (1 / 8, 1 / 8)), (-1e6, (1 / 8, 1 / 8)), (1e6, (1e-6, 1e-6)),
    (1.0, (1e6, 1e6)), (1e-3, (1e-6, 1e6))]


def extreme_image():
    """8×8: a one-texel spike on 0, a constant-1 corner block and a constant-0 remainder."""
    h = np.zeros((8, 8), np.float32)
    h[2, 2] = 1.0
    h[5:, 5:] = 1.0
    return h


def clamped_sampler(h):
    """numpy twin of a Closest, EXTEND image lookup of ``h`` (row 0 at v = 1)."""
    rows, cols = h.shape

    def sample(q):
        row = np.clip(rows - 1 - np.floor(q[..., 1] * rows), 0, rows - 1).astype(int)
        col = np.clip(np.floor(q[..., 0] * cols), 0, cols - 1).astype(int)
        return h[row, col]
    return sample


def test_extreme_cases_nodes_are_finite_unit_normals():
    h = extreme_image()
    image = blender_image(h)
    plane = render.uv_plane(size=2.0, location=(-1.0, 0.0, 0.0))
    _, tree, _ = render.emission_material(obj=plane)
    g = Graph(tree)
    uv = g.out(g.node("ShaderNodeTexCoord"), "UV")
    group = nodes.ensure(nodes.image_height_group(image, extension="EXTEND"), scheme=4)
    aovs = {}
    for index, (strength, texel) in enumerate(EXTREMES):
        for scheme in (8, "sobel"):  # inline, numbers folded
            def sample(q):
                return g.image(image, q, interpolation="Closest", extension="EXTEND").x
            normal = nodes.normal_from_height(g, sample, uv, scheme=scheme, texel=texel, strength=strength)
            render.aov_output(tree, normal.socket, f"x{index}{scheme}")
            aovs[f"x{index}{scheme}"] = "COLOR"
        node = group_node(tree, group, uv.socket, **{"Strength": strength, "Texel U": texel[0], "Texel V": texel[1]})
        render.aov_output(tree, node.outputs["Normal"], f"x{index}g")
        aovs[f"x{index}g"] = "COLOR"
    render.camera_ortho(scale=2.0, target=(-1.0, 0.0, 0.0))
    result = render.render(aovs=aovs, resolution=(8, 8))
    for index, (strength, texel) in enumerate(EXTREMES):
        for key, scheme in ((f"x{index}8", 8), (f"x{index}sobel", "sobel"), (f"x{index}g", 4)):
            got = result.aovs[key]
            assert np.isfinite(got).all(), key
            assert np.allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-5), key
            expected = normals.normal_at(clamped_sampler(h), pixel_uv(8, 8), scheme=scheme, texel=texel,
                                         strength=strength)
            if texel[0] < 1e-3:  # the neighbours sit in the same texel: flat
                assert np.abs(got - [0, 0, 1]).max() < 1e-6, key
            else:
                assert np.nanmax(normals.angle_deg(got, expected)) < 0.05, key


def test_extreme_cases_group_in_both_engines(engine):
    """The node group alone (an EEVEE shader of all the inline cases above compiles for minutes
    in software GL): finite, unit (to EEVEE's half floats) and as numpy says."""
    h = extreme_image()
    image = blender_image(h)
    plane = render.uv_plane(size=2.0)
    _, tree, _ = render.emission_material(obj=plane)
    uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
    group = nodes.ensure(nodes.image_height_group(image, extension="EXTEND"), scheme=4)
    aovs = {}
    for index, (strength, texel) in enumerate(EXTREMES):
        node = group_node(tree, group, uv, **{"Strength": strength, "Texel U": texel[0], "Texel V": texel[1]})
        render.aov_output(tree, node.outputs["Normal"], f"x{index}")
        aovs[f"x{index}"] = "COLOR"
    render.camera_ortho(scale=2.0)
    result = render.render(aovs=aovs, resolution=(8, 8), engine=engine)
    for index, (strength, texel) in enumerate(EXTREMES):
        got = result.aovs[f"x{index}"]
        expected = normals.normal_at(clamped_sampler(h), pixel_uv(8, 8), scheme=4, texel=texel, strength=strength)
        assert np.isfinite(got).all(), index
        assert np.allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-5 if engine == "cycles" else 2 * F16_ULP)
        assert np.abs(got - expected).max() <= (1e-5 if engine == "cycles" else F16_ULP), index


def test_extreme_cases_osl_are_finite_unit_normals(tmp_path):
    h = extreme_image()
    path = tmp_path / "extreme.exr"
    exr.write_exr(path, {"Y": h})
    cases = [image_case(path, scheme=s, strength=strength, texel=texel)
             for strength, texel in EXTREMES[:4] for s in (8, "central")]
    for got in osl_planes(cases, 8):
        assert np.isfinite(got).all() and np.allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-5)


def test_nodes_built_follow_the_scheme_and_groups_are_reused():
    source = procedural_height_group()
    counts = {}
    for scheme in normals.SCHEMES:
        group = nodes.ensure(source, scheme=scheme, name=f"N {scheme}")
        counts[scheme] = count_nodes(group, recursive=False)
    reads = {s: counts[s]["ShaderNodeGroup"] for s in normals.SCHEMES}
    assert reads == {2: 3, 4: 5, 8: 9, "central": 4, "sobel": 8}
    assert counts[2]["ShaderNodeVectorMath"] < counts[4]["ShaderNodeVectorMath"] < counts[8]["ShaderNodeVectorMath"]
    # cross products: 1, 4, 8 as in the thesis' table; normalisations 3, 5, 11; none / one for
    # central and Sobel (their vector nodes are the UV offsets and the final normalize)
    cross = {}
    unit = {}
    for scheme in normals.SCHEMES:
        tree = bpy.data.node_groups[f"N {scheme}"]
        ops = [n.operation for n in tree.nodes if n.bl_idname == "ShaderNodeVectorMath"]
        cross[scheme], unit[scheme] = ops.count("CROSS_PRODUCT"), ops.count("NORMALIZE")
    assert cross == {2: 1, 4: 4, 8: 8, "central": 0, "sobel": 0}
    assert unit == {2: 3, 4: 5, 8: 11, "central": 1, "sobel": 1}

    first = nodes.ensure(source, scheme=4)
    material = new_material("User")
    material.node_tree.nodes.new("ShaderNodeGroup").node_tree = first
    before = len(bpy.data.node_groups)
    assert nodes.ensure(source, scheme=4) == first and len(bpy.data.node_groups) == before
    rebuilt = nodes.ensure(source, scheme=2)
    assert rebuilt.name == nodes.GROUP_NAME and len(bpy.data.node_groups) == before
    user = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup")
    assert user.node_tree == rebuilt


def test_osl_parameters_state_the_builder_params():
    tree = bpy.data.node_groups.new("Scratch", "ShaderNodeTree")
    node = osl_support.script_node(tree, osl_support.osl_source("normals"), name="Bumpkit Normals")
    for param, socket in ((nodes.STRENGTH, "Strength"), (nodes.TEXEL_U, "TexelU"), (nodes.TEXEL_V, "TexelV")):
        assert node.inputs[socket].default_value == pytest.approx(param.default, rel=1e-7)
    assert node.inputs["Scheme"].default_value == str(normals.DEFAULT_SCHEME)
    text = (osl_support.OSL_DIR / "normals.osl").read_text()
    for param, socket in ((nodes.STRENGTH, "Strength"), (nodes.TEXEL_U, "TexelU"), (nodes.TEXEL_V, "TexelV")):
        line = text.split(f"float {socket} =")[1].split("\n")[0]
        low, high = re.search(r"float min = ([-+.e\d]+), float max = ([-+.e\d]+)", line).groups()
        assert (float(low), float(high)) == (param.min, param.max)


def test_bad_builder_input_is_refused():
    tree = bpy.data.node_groups.new("Scratch", "ShaderNodeTree")
    g = Graph(tree)
    uv = g.combine(0.5, 0.5, 0.0)
    with pytest.raises(ValueError, match=r"scheme='five'"):
        nodes.normal_from_height(g, lambda q: q.x, uv, scheme="five")
    with pytest.raises(ValueError, match=r"texel=\(0.0, 0.1\)"):
        nodes.normal_from_height(g, lambda q: q.x, uv, texel=(0.0, 0.1))
    with pytest.raises(ValueError, match=r"height_group='Scratch': needs a Vector input \"UV\""):
        nodes.ensure(tree)
    assert math.isclose(nodes.STRENGTH.default, 0.05)


def test_world_normal_output_follows_rotation_and_mirrored_uvs(engine):
    """Three planes share one material: as built, turned 90° about Z, and with U mirrored.
    World = tangent on the first; (−y, x, z) on the turned one; (−x, y, z) on the mirrored one
    (the UV map's tangent sign at work)."""
    group = nodes.ensure(procedural_height_group(), scheme=4, world=True)
    material, tree, _ = render.emission_material()
    planes = plane_grid([f"Plane{index}" for index in range(3)], size=2.0, material=material)
    planes[1].rotation_euler = (0.0, 0.0, math.pi / 2)
    uv = planes[2].data.uv_layers[0].data
    coords = np.empty(len(uv) * 2, np.float32)
    uv.foreach_get("uv", coords)
    coords[0::2] = 1.0 - coords[0::2]
    uv.foreach_set("uv", coords)
    node = group_node(tree, group, tree.nodes.new("ShaderNodeTexCoord").outputs["UV"],
                      **{"Strength": 0.04, "Texel U": 0.01, "Texel V": 0.02})
    render.aov_output(tree, node.outputs["Normal"], "t")
    render.aov_output(tree, node.outputs["World Normal"], "w")
    result = render.render(aovs={"t": "COLOR", "w": "COLOR"}, resolution=(48, 16), engine=engine)
    t, w = result.aovs["t"], result.aovs["w"]
    turned = [lambda n: n, lambda n: np.stack([-n[..., 1], n[..., 0], n[..., 2]], -1),
              lambda n: np.stack([-n[..., 0], n[..., 1], n[..., 2]], -1)]
    tolerance = 0.01 if engine == "cycles" else 0.1  # EEVEE: half floats through a colour
    for index, turn in enumerate(turned):
        part = slice(16 * index, 16 * (index + 1))
        tangent = t[:, part]
        assert normals.angle_deg(tangent, [0, 0, 1]).max() > 3.0  # a real relief
        angle = normals.angle_deg(w[:, part], turn(tangent))
        assert np.nanmax(angle) < tolerance and not np.isnan(angle).any(), (index, np.nanmax(angle))
