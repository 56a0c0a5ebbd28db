# SPDX-License-Identifier: GPL-3.0-or-later
"""The cone search in the node group and the OSL script, rendered and compared with numpy."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import osl_support
from bumpkit.addon.core import cone, pom as core
from bumpkit.addon.exr import write_exr
from bumpkit.node_groups import pom as builder
from test_pom_nodes import AOVS, _assert_uv_close, _frame_aovs, _near_ties, _plane, _pom_material, _rays_for

OPTIONS = dict(depth=0.08, min_steps=4, max_steps=12, refinement="secant", refine_steps=2)


def cone_field(size=40, kind="conservative"):
    """A cone map (size, size, 2) of ``kind`` of hills, texel noise and a one-texel wall."""
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:size, 0:size] / size
    heights = 0.45 + 0.3 * np.sin(2 * np.pi * x) * np.sin(2 * np.pi * y) + 0.15 * rng.random((size, size))
    heights[size // 2, 4: size - 4] = 1.0
    return cone.cone_map(heights.astype(np.float32), kind=kind)


def _exr_image(tmp_path, packed):
    path = tmp_path / "cones.exr"
    write_exr(path, {"R": packed[..., 0], "G": packed[..., 1], "B": np.zeros(packed.shape[:2], np.float32)})
    image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = "Non-Color"
    return image


def _osl_view(frame, mask, camera):
    n = frame.aovs["frame_n"][mask].astype(np.float64)
    t = frame.aovs["frame_t"][mask].astype(np.float64)
    t = t - n * (t * n).sum(-1, keepdims=True)
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    b = np.cross(n, t)
    back = np.array(camera.matrix_world, np.float64)[:3, 2]
    back /= np.linalg.norm(back)
    view = np.stack([(t * back).sum(-1), (b * back).sum(-1), (n * back).sum(-1)], -1)
    return view / np.linalg.norm(view, axis=-1, keepdims=True)


def _samplers(packed):
    return core.bilinear_sampler(packed[..., 0]), core.bilinear_sampler(packed[..., 1])


@pytest.mark.osl
@pytest.mark.parametrize("kind", cone.KINDS)
@pytest.mark.parametrize("backend", ["nodes", "osl"])
def test_cone_search_matches_numpy_in_nodes_and_osl(tmp_path, backend, kind):
    """Either kind of cone map (core.cone) is traced by the same cone search."""
    packed = cone_field(kind=kind)
    if kind == "relaxed":  # the relaxed cones are wider somewhere, so the map tells the kinds apart
        assert (packed[..., 1] > cone_field()[..., 1] * 1.01).mean() > 0.02
    image = _exr_image(tmp_path, packed)
    group = builder.ensure(image, name="POM cone", search="cone", max_steps=OPTIONS["max_steps"],
                           refinement="secant", refine_steps=2)
    nodes = _plane("cone nodes", -1.0, material=_pom_material("cone nodes", group,
                                                              {"Min Steps": 4, "Depth": OPTIONS["depth"]}))
    material, tree, emission = render.emission_material("cone osl")
    script = builder.osl_script_node(tree, image=image, name="POM cone osl")
    uvmap = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uvmap.outputs["UV"], script.inputs["UV"])
    settings = {"Interpolation": "linear", "Depth": OPTIONS["depth"], "MinSteps": 4, "MaxSteps": OPTIONS["max_steps"],
                "Refinement": 3, "RefineSteps": 2, "Search": 1, "NormalScheme": "none"}
    for key, value in settings.items():
        script.inputs[key].default_value = value
    tree.links.new(script.outputs["TracedUV"], emission.inputs["Color"])
    _frame_aovs(tree)
    osl = _plane("cone osl", 1.0, material=material)
    resolution = (96, 48)
    camera = render.camera_ortho(scale=4.0, view_deg=65.0, azimuth_deg=200.0)
    frame = render.render(aovs=AOVS, resolution=resolution)
    traced = render.render(osl=True, resolution=resolution)
    sample_height, sample_cone = _samplers(packed)

    def trace(u, v, search="cone"):
        return core.trace(sample_height, u, v, search=search, sample_cone=sample_cone, **OPTIONS)

    for name, plane, uv in (("nodes", nodes, frame.aovs["uv"]), ("osl", osl, traced.rgb)):
        if name != backend:
            continue
        mask, uv0, view = _rays_for(plane, camera, frame, resolution)
        if name == "osl":  # OSL's frame: dP/du made perpendicular to the shading normal (test_pom_render)
            view = _osl_view(frame, mask, camera)
        expected = trace(uv0, view)
        linear = trace(uv0, view, search="linear")
        assert np.abs(expected.uv - linear.uv).max() * 40 > 0.5  # the searches differ: the test tells them apart
        ties = _near_ties(trace, uv0, view)
        print(name, int(mask.sum()), "pixels,", int(ties.sum()), "near-ties")
        _assert_uv_close(f"cone {name}", uv[mask][:, :2], expected.uv, ties)


def test_a_cone_search_needs_a_cone_map_image():
    height = builder.demo_height_group()
    with pytest.raises(ValueError, match="with search='cone': allowed is a cone map image"):
        builder.ensure(height, name="POM no cones", search="cone")
    with pytest.raises(ValueError, match="search='steps': allowed are linear, cone"):
        builder.ensure(height, name="POM no cones", search="steps")
    assert "POM no cones" not in bpy.data.node_groups


def test_a_cone_stage_costs_seven_nodes_more_than_a_linear_one(tmp_path):
    """The cone stage's drop in four nodes (node_groups/pom.py _cone_search): 20 a stage against 13."""
    from bumpkit.addon.compat import separate_xyz_holds_unread_outputs
    from bumpkit.node_groups.graph import count_nodes

    image = _exr_image(tmp_path, cone_field(8))

    def per_stage(search):
        small, large = (sum(count_nodes(builder.ensure(image, name=f"{search} {steps}", search=search, max_steps=steps,
                                                       refinement="secant", refine_steps=3, clamp_uv=True)).values())
                        for steps in (8, 16))
        return (large - small) / 8

    # before 5.2 a cone read takes the height and the cone ratio as two dot products, not one Separate XYZ
    cone_stage = 21 if separate_xyz_holds_unread_outputs() else 20
    assert per_stage("linear") == 13 and per_stage("cone") == cone_stage
