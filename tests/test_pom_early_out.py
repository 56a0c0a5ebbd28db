# SPDX-License-Identifier: GPL-3.0-or-later
"""Cycles' early-out branches of the tracer's search (pom.early_out_shader) in the Parallax and
Roughened materials: they exist where ``compat.cycles_early_out`` allows them, and they render
the image of the one chain of every stage."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import compat
from bumpkit.addon import generators as gen
from bumpkit.addon.bench.cost import BRICK_HEAVY
from bumpkit.addon.generators.materials import SHADOW_SAMPLES
from bumpkit.node_groups import pom
from scenes import material_outputs

VALUES = {"Max Steps": 16, "Refinement": "secant", "Shadows": True, "Silhouette": True, "Depth": 0.08}


def _branch_factors(material):
    """The "Go k" factors of the Mix Shaders down Cycles' output, and the shader at the bottom."""
    outputs = material_outputs(material)
    assert sorted(outputs) == ["CYCLES", "EEVEE"]
    shader, factors = outputs["CYCLES"].inputs["Surface"].links[0].from_node, []
    while shader.bl_idname == "ShaderNodeMixShader":
        factors.append(shader.inputs[0].links[0].from_socket.name)
        assert shader.inputs[1].links[0].from_node.bl_idname == "ShaderNodeBsdfPrincipled"
        shader = shader.inputs[2].links[0].from_node
    return factors, shader


def _height_image(size=32):
    """Hills with texel noise and a one-texel wall: rays of the cone search hit at many stages."""
    rng = np.random.default_rng(5)
    y, x = np.mgrid[0:size, 0:size] / size
    heights = 0.45 + 0.3 * np.sin(2 * np.pi * x) * np.sin(2 * np.pi * y) + 0.15 * rng.random((size, size))
    heights[size // 2, 4: size - 4] = 1.0
    image = bpy.data.images.new("heights", size, size, float_buffer=True)
    image.pixels.foreach_set(np.repeat(heights.astype(np.float32).ravel(), 4))
    return image


# the cone search's tree with eight stops needs more than Cycles' SVM stack before 5.2 (the
# sidebar builds four stops; compat.cycles_early_out is measured for those)
CONE_PLACEMENT = "eight" if bpy.app.version >= (5, 2, 0) else "four"


@pytest.mark.parametrize("search, placement", [("linear", "four"), ("linear", "eight"), ("cone", CONE_PLACEMENT)])
def test_parallax_cycles_branches_render_the_one_chain_image(addon, search, placement, capfd, monkeypatch):
    """With silhouette and secant, and self-shadow where this Blender builds the branches with it
    (without, after checking that it builds one chain), either search (linear: the demo relief;
    cone: a height image's cone map): the branches (Cycles' output) against the chain alone
    (EEVEE's output made the only one); rays hit before the first stop, between stops and after
    the last (the Go flags as AOVs), so every branch is rendered. The materials' 4 stops and the 8
    of ``pom.hit_stops``: nine Principled BSDFs, 108 closures by Cycles' count, past its 64; a
    shading point allocates only its branch's, and the SVM stack holds the tree."""
    if placement == "eight":
        eight = pom.hit_stops
        monkeypatch.setattr(pom, "hit_stops", lambda max_steps, count: eight(max_steps))
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(60.0, azimuth_deg=-90.0, distance=3.0, fov_deg=45.0)
    light = render.sun((0.9, 0.2, -0.3), strength=3.0)
    render.world_color((0.2, 0.2, 0.22))
    values = VALUES if search == "linear" else {**VALUES, "Search": "cone", "Height Image": _height_image()}
    if not compat.cycles_early_out("heightmap", VALUES["Max Steps"], SHADOW_SAMPLES):
        material, _ = gen.apply([plane], "parallax", values, backend="NODES", light=light)
        assert list(material_outputs(material)) == ["ALL"]
        values = {**values, "Shadows": False}
    material, problems = gen.apply([plane], "parallax", values, backend="NODES", light=light)
    assert problems == []
    stops = pom.hit_stops(16, 4)
    assert stops == {"four": (2, 4, 6, 9), "eight": (1, 2, 4, 5, 6, 7, 8, 10)}[placement]
    factors, last = _branch_factors(material)
    assert factors == [f"Go {k}" for k in stops]
    assert last == material_outputs(material)["EEVEE"].inputs["Surface"].links[0].from_node  # the chain's own BSDF
    capfd.readouterr()
    branches = render.render(resolution=(48, 48)).combined
    printed = "".join(capfd.readouterr())
    assert "stack" not in printed.lower(), printed  # Cycles' warning "out of SVM stack space"
    if bpy.app.version >= (5, 3, 0):  # older Cycles log warnings only at a raised log level (GLOG_v)
        assert ("closures exceeded: 108 > 64" in printed) == (placement == "eight")  # its count caps the allocation only

    tree = material.node_tree
    tracer = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup" and f"Go {stops[0]}" in n.outputs)
    stages = {n.node_tree.name for n in tracer.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"}
    assert any(name.startswith(pom.CONE_STAGE_GROUP_NAME) for name in stages) == (search == "cone")
    for k in stops:  # a separate render: AOVs make Cycles run what they read on every path
        render.aov_output(tree, tracer.outputs[f"Go {k}"], f"go_{k}")
    goes = render.render(resolution=(48, 48), aovs={f"go_{k}": "VALUE" for k in stops})
    covered = goes.alpha > 0.5
    going = np.array([goes.aovs[f"go_{k}"][covered] for k in stops])
    taken = (going == 1.0).sum(0)  # the branch of each pixel: 0 after the first stop .. len(stops) after the last stage
    counts = np.bincount(taken, minlength=len(stops) + 1)
    assert (counts[1:-1] > 0).sum() >= len(stops) // 2 and counts[-1] > 0, counts  # branches between and the last
    assert counts[:2].sum() > 0, counts  # some pixels leave at the first or second stop

    tree.nodes.remove(material_outputs(material)["CYCLES"])
    material_outputs(material)["EEVEE"].target = "ALL"
    chain = render.render(resolution=(48, 48)).combined
    assert chain[..., :3].max() > 0.05
    difference = np.abs(branches - chain).max(-1)
    assert difference.max() <= 1e-6, ((difference > 1e-6).sum(), difference.max())


def test_roughened_has_the_branches(addon):
    plane = render.uv_plane(size=2.0)
    material, problems = gen.apply([plane], "roughened", {"Max Steps": 8, "Patch Size": "9"}, backend="NODES")
    assert problems == []
    assert _branch_factors(material)[0] == [f"Go {k}" for k in pom.hit_stops(8, 4)]


def _renders_the_one_chain_image(material, capfd, resolution=(24, 24)):
    """Cycles compiles ``material``'s early-out tree (a shader over the SVM stack compiles empty,
    renders black and says "out of SVM stack space") and renders the image of its one chain."""
    capfd.readouterr()
    branches = render.render(resolution=resolution).combined
    assert "out of SVM stack space" not in "".join(capfd.readouterr())  # logged to stdout or stderr
    material.node_tree.nodes.remove(material_outputs(material)["CYCLES"])
    material_outputs(material)["EEVEE"].target = "ALL"
    chain = render.render(resolution=resolution).combined
    assert chain[..., :3].max() > 0.05
    difference = np.abs(branches - chain).max(-1)
    assert difference.max() <= 1e-6, ((difference > 1e-6).sum(), difference.max())


def test_the_largest_heightmap_tree_the_gate_allows_fits_cycles_stack(addon, capfd):
    """Roughened with the most stages of the sidebar's 32, 64 and 128 that get the branches on
    this Blender (``compat.cycles_early_out``), self-shadow where they get them with it, 33²
    patches and secant: Cycles compiles the branches and renders the one chain's image."""
    steps = max(n for n in (32, 64, 128) if compat.cycles_early_out("heightmap", n, 0))
    values = {"Max Steps": steps, "Patch Size": "33", "Refinement": "secant",
              "Shadows": compat.cycles_early_out("heightmap", steps, SHADOW_SAMPLES)}
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(60.0, azimuth_deg=-90.0, distance=3.0, fov_deg=45.0)
    light = render.sun((0.9, 0.2, -0.3), strength=3.0)
    material, problems = gen.apply([plane], "roughened", values, backend="NODES", light=light)
    assert problems == []
    assert _branch_factors(material)[0] == [f"Go {k}" for k in pom.hit_stops(steps, 4)]
    _renders_the_one_chain_image(material, capfd)


def test_the_most_shadow_samples_the_gate_allows_fit_cycles_stack(addon, capfd):
    """The sidebar's brick wall (the exact tracer) with the most self-shadow samples of 0, 8,
    16, 24, 32 and 64 that get the branches on this Blender (``compat.cycles_early_out``)
    compiles them and renders the one chain's image."""
    samples = max(n for n in (0, 8, 16, 24, 32, 64) if compat.cycles_early_out("exact brick", 5, n))
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=50.0)
    light = render.sun((0.3, -0.4, -1.0), strength=3.0)
    material, problems = gen.apply([plane], "brick_wall", {"Shadow Steps": samples}, light=light)
    assert problems == [] and material["bumpkit_note"].startswith("Tracing: exact bricks, 5 cell steps")
    assert sorted(material_outputs(material)) == ["CYCLES", "EEVEE"]
    _renders_the_one_chain_image(material, capfd)


# 4.2's peak stack slots (over 255 for each with Separate XYZ reads): the one chain 131; the one
# chain 201 (23 cell steps); the early-out tree 106
HEAVIEST = {
    "brick wall, step tracer": ("brick_wall", BRICK_HEAVY),
    "brick wall, exact tracer": ("brick_wall", {"Tracing": "EXACT", "Depth": 0.03, "Shadow Steps": 4}),
    "parallax": ("parallax", {"Max Steps": 128, "Refinement": "secant", "Shadows": True}),
}


@pytest.mark.parametrize("case", HEAVIEST)
def test_the_heaviest_tracers_compile_and_render_lit(addon, capfd, case):
    """The sidebar's heaviest tracers fit Cycles' SVM stack (a shader over it compiles empty and
    renders black): before 5.2 because the groups read Separate XYZ components as dot products
    (``compat.separate_xyz_holds_unread_outputs``); with the early-out tree where this Blender
    builds it (``compat.cycles_early_out``), which renders the one chain's image."""
    key, values = HEAVIEST[case]
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    light = render.sun((0.3, -0.4, -1.0), strength=3.0)
    material, problems = gen.apply([plane], key, values, backend="NODES", light=light)
    assert problems == []
    if sorted(material_outputs(material)) == ["CYCLES", "EEVEE"]:
        _renders_the_one_chain_image(material, capfd, resolution=(8, 8))
        return
    capfd.readouterr()
    image = render.render(resolution=(8, 8)).combined
    assert "out of SVM stack space" not in "".join(capfd.readouterr())
    assert image[..., :3].max() > 0.05


EXTREMES = {"exact": {"Tracing": "EXACT", "Depth": 0.05, "Shadow Steps": 64},
            "steps": {"Tracing": "STEPS", "Depth": 0.05, "Shadow Steps": 64, "Max Steps": 256},
            "auto": {"Tracing": "AUTO", "Depth": 0.05, "Shadow Steps": 4}}


@pytest.mark.parametrize("case", EXTREMES)
def test_the_brick_walls_extreme_settings_fit_cycles_stack_or_say_what_changed(addon, capfd, case):
    """The brick wall at the sidebar's extremes (Depth 0.05, Shadow Steps 64) renders lit and
    without "out of SVM stack space" on every Blender: before 5.2 it lowers the shadow samples or
    takes the step tracer where its stack would overflow, and the note says so; from 5.2 nothing
    changes."""
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    light = render.sun((0.3, -0.4, -1.0), strength=3.0)
    material, problems = gen.apply([plane], "brick_wall", EXTREMES[case], backend="NODES", light=light)
    assert problems == []
    capfd.readouterr()
    image = render.render(resolution=(4, 4), samples=1).combined
    assert "out of SVM stack space" not in "".join(capfd.readouterr())
    assert image[..., :3].max() > 0.05
    note = material["bumpkit_note"]
    if bpy.app.version >= (5, 2, 0):
        assert "stack" not in note and note.startswith("Tracing: exact" if case != "steps" else "Tracing: steps")
    elif case == "auto":
        assert note == ("Tracing: steps; exact bricks' 33 cell steps and 4 shadow steps do not fit: "
                        "Cycles before Blender 5.2 has too little shader stack")
    else:
        assert note.endswith(f"; Shadow Steps 64 → {0 if case == 'exact' else 24}: Cycles before Blender 5.2 has "
                             "too little shader stack for more"), note


@pytest.mark.parametrize("stops, message", [
    ((4, 4), r"stops=\[4, 4\]: allowed are rising whole numbers 1 to 15 \(below max_steps\)"),
    ((16,), r"stops=\[16\]: allowed are rising whole numbers 1 to 15"),
    ((4,), r"stops=\[4\] with spare_stages='halve': allowed only with spare_stages 'freeze'"),
])
def test_bad_stops_are_refused_before_anything_is_built(stops, message):
    spare = "halve" if stops == (4,) else "freeze"
    with pytest.raises(ValueError, match=message):
        pom.ensure(name="Refused", max_steps=16, stops=stops, spare_stages=spare)
    assert "Refused" not in bpy.data.node_groups


def test_the_gate_refuses_an_unknown_tracer():
    with pytest.raises(ValueError, match=r"tracer='cones': allowed are 'heightmap', 'brick steps', 'exact brick'"):
        compat.cycles_early_out("cones", 8, 0)
