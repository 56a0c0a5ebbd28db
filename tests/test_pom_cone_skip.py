# SPDX-License-Identifier: GPL-3.0-or-later
"""The linear search started below the first cone step (``cone_skip``): numpy's trace keeps the
bracket and hits sooner, the node group matches numpy, and its early-out tree renders its chain's
image bit for bit."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.core import pom as core
from bumpkit.addon.exr import write_exr
from bumpkit.node_groups import pom as builder
from bumpkit.node_groups.graph import S, Graph
from test_pom_cone import _exr_image, _samplers, cone_field
from test_pom_nodes import AOVS, _assert_uv_close, _frame_aovs, _near_ties, _plane, _rays_for

OPTIONS = dict(depth=0.08, min_steps=4, max_steps=16, refinement="secant", refine_steps=2)
STOPS = (2, 4, 6, 9)


def _one_channel_image(tmp_path, name, values):
    path = tmp_path / f"{name}.exr"
    write_exr(path, {"Y": values})
    image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = "Non-Color"
    return image


def _trace(packed, uv, view, cone_skip, steps=1):
    sample_height, sample_cone = _samplers(packed)
    return core.trace(sample_height, uv, view, sample_cone=sample_cone, cone_skip=cone_skip, cone_skip_steps=steps,
                      **OPTIONS)


def test_the_skip_keeps_the_trace_and_hits_stages_sooner():
    packed = cone_field()
    rng = np.random.default_rng(7)
    uv = rng.random((4000, 2)).astype(np.float32)
    lean = np.radians(rng.uniform(20.0, 75.0, len(uv)))
    view = np.stack([0.3 * np.sin(lean), -np.sin(lean), np.cos(lean)], -1)
    view = (view / np.linalg.norm(view, axis=-1, keepdims=True)).astype(np.float32)
    plain, skipped = _trace(packed, uv, view, False), _trace(packed, uv, view, True)
    assert np.abs(skipped.uv - plain.uv).max() < 1e-5  # the same bracket: roundings apart
    assert (skipped.searched <= plain.searched).all()
    assert plain.searched.mean() - skipped.searched.mean() > 1.0, (plain.searched.mean(), skipped.searched.mean())
    twice = _trace(packed, uv, view, True, steps=2)  # the second cone step, from where the first ends
    assert np.abs(twice.uv - plain.uv).max() < 1e-5
    assert (twice.searched <= skipped.searched).all()
    assert skipped.searched.mean() - twice.searched.mean() > 0.5, (skipped.searched.mean(), twice.searched.mean())


def _tree_material(name, group, sockets):
    """The tracer's early-out tree emitting the traced UV (``pom.early_out_shader``)."""
    material, tree, emission = render.emission_material(name)
    node = builder.node(tree, group)
    for key, value in sockets.items():
        node.inputs[key].default_value = value
    g = Graph(tree)

    def emit(uv):
        branch = tree.nodes.new("ShaderNodeEmission")
        tree.links.new(uv, branch.inputs["Color"])
        return S(g, branch.outputs[0])

    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    shader = builder.early_out_shader(g, node, STOPS, lambda k: emit(node.outputs[f"UV {k}"]), emit(node.outputs["UV"]))
    tree.links.new(shader.socket, output.inputs["Surface"])
    tree.nodes.remove(emission)
    return material, tree, node


@pytest.mark.parametrize("steps", [1, 2])
def test_the_skip_matches_numpy_and_its_tree_renders_its_chain(tmp_path, steps):
    packed = cone_field()
    sockets = {"Min Steps": OPTIONS["min_steps"], "Depth": OPTIONS["depth"]}
    group = builder.ensure(_one_channel_image(tmp_path, "heights", packed[..., 0]), name=f"POM cone skip {steps}",
                           max_steps=OPTIONS["max_steps"], refinement="secant", refine_steps=OPTIONS["refine_steps"],
                           cone_skip=_one_channel_image(tmp_path, "cones", packed[..., 1]), cone_skip_steps=steps,
                           stops=STOPS)
    material, tree, node = _tree_material("cone skip", group, sockets)
    plane = _plane("cone skip", 0.0, material=material)
    resolution = (64, 64)
    camera = render.camera_ortho(scale=2.4, view_deg=60.0, azimuth_deg=200.0)
    branches = render.render(resolution=resolution).rgb
    render.aov_output(tree, node.outputs["UV"], "uv")  # the chain's UV (an AOV runs every stage)
    _frame_aovs(tree)
    frame = render.render(aovs=AOVS, resolution=resolution)
    mask, uv0, view = _rays_for(plane, camera, frame, resolution)
    expected = _trace(packed, uv0, view, True, steps)
    fewer = _trace(packed, uv0, view, bool(steps - 1), max(steps - 1, 1))  # no skip, or one cone step less
    assert (expected.searched < fewer.searched).mean() > (0.5 if steps == 1 else 0.2)  # the step skips here
    ties = _near_ties(lambda u, v: _trace(packed, u, v, True, steps), uv0, view)
    _assert_uv_close("cone skip", frame.aovs["uv"][mask][:, :2], expected.uv, ties)
    assert np.array_equal(branches[mask], frame.aovs["uv"][mask])  # the tree: its chain's image, bit for bit


@pytest.mark.parametrize("options, message", [
    (dict(search="cone"), "with search='cone', spare_stages='freeze': allowed only with search 'linear'"),
    (dict(spare_stages="halve"), "with search='linear', spare_stages='halve': allowed only"),
    (dict(cones="group"), "allowed are None and an image of the height's cone ratios"),
    (dict(cone_skip_steps=3), "cone_skip_steps=3: allowed are 1 and 2")])
def test_the_skip_needs_the_linear_search_frozen_and_a_cone_map(tmp_path, options, message):
    cones = builder.demo_height_group() if options.pop("cones", None) else _exr_image(tmp_path, cone_field())
    with pytest.raises(ValueError, match=message):
        builder.ensure(cones, name="POM bad skip", cone_skip=cones, **options)
    assert "POM bad skip" not in bpy.data.node_groups
