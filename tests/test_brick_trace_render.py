# SPDX-License-Identifier: GPL-3.0-or-later
"""The exact brick tracer's node group against its numpy reference (Cycles, exact mode)."""

import math

import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.bench import brick as bench
from bumpkit.addon.core import brick as core
from bumpkit.addon.core import brick_trace
from bumpkit.node_groups.brick_trace import QUICK_GO
from bumpkit.node_groups.brick_wall import brick_wall_material, early_out_stops, exact_cell_steps
from bumpkit.node_groups.graph import count_nodes
from imagetest import nonfinite_pixels
from scenes import early_out_self_shadow, material_outputs, mirror_u, sunlit_wall

VALUES = dict(bricks_x=4, bricks_y=8, mortar=0.125, bevel=0.0, tilt=0.3, height_variance=0.2, seed=4)
DEPTH = 0.05


def _scene(view_deg, **options):
    plane = render.uv_plane(2.0)
    material = brick_wall_material(obj=plane, depth=DEPTH, aovs=True, tracing="exact", **{**VALUES, **options})
    uv = material.node_tree.nodes.new("ShaderNodeUVMap")
    render.aov_output(material.node_tree, uv.outputs["UV"], "uv")
    tracer = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and "Cell Steps" in n.outputs)
    render.aov_output(material.node_tree, tracer.outputs["Normal"], "normal")
    render.sun((0.3, -0.4, -1.0))
    render.world_color((0.05, 0.05, 0.05))
    render.camera_ortho(2.0, view_deg=view_deg, azimuth_deg=30.0)
    return material


@pytest.mark.parametrize("view_deg", [60.0, 80.0])
def test_exact_nodes_match_the_numpy_reference(view_deg):
    """Traced UV, height and brick id of the render equal ``brick_trace.trace_bricks`` fed the
    surface UVs and the view the renderer used (fitted from the render, as the step tracer's
    test does); at most 0.1 % of the pixels may take the other branch of a float32 near-tie."""
    _scene(view_deg, cell_steps=12)
    result = render.render(aovs={"uv": "COLOR", "traced_uv": "COLOR", "traced_height": "VALUE", "brick_id": "VALUE",
                                 "normal": "COLOR"}, resolution=(48, 48))
    covered = result.alpha > 0.5
    uv0 = result.aovs["uv"][..., :2][covered]
    rendered_uv = result.aovs["traced_uv"][..., :2][covered]
    rendered_h = result.aovs["traced_height"][covered]
    view = _fitted_view(uv0, rendered_uv, rendered_h, view_deg)
    traced, normal = brick_trace.trace_bricks(uv0, view, depth=DEPTH, cell_steps=12, normals=True, **VALUES)
    error = np.abs(rendered_uv - traced.uv).max(-1)
    differ = error > 1e-6
    assert differ.mean() <= 0.001, (differ.sum(), np.sort(error)[-5:])
    assert np.allclose(rendered_h[~differ], traced.height[~differ], atol=1e-6)
    field = core.brick_field(traced.uv[:, 0], traced.uv[:, 1], **VALUES)
    assert np.array_equal(result.aovs["brick_id"][covered][~differ], field["id"][~differ])
    assert traced.steps.max() > 1  # rays crossed pieces before their hits
    # the plane's tangent frame is the world's (U along x, V along y, normal z)
    rendered_normal = result.aovs["normal"][..., :3][covered]
    assert np.abs(rendered_normal[~differ] - normal[~differ]).max() < 5e-5  # the render's frame is tilted by ~1.5e-5
    assert (normal[:, 2] == 0).any()  # side walls among the hits


def test_exact_tracer_reads_the_tangent_frame_of_a_mirrored_uv_island():
    """On a plane whose UVs are mirrored in u the tangent runs along −x and the bitangent's
    sign is −1: the traced UVs and normals are numpy's with the tangent-space view mirrored in
    x, the normals turned back into the world by the mirrored frame."""
    import bpy

    _scene(60.0, cell_steps=12)
    mirror_u(next(o for o in bpy.data.objects if o.type == "MESH"))
    result = render.render(aovs={"uv": "COLOR", "traced_uv": "COLOR", "traced_height": "VALUE", "normal": "COLOR"},
                           resolution=(48, 48))
    covered = result.alpha > 0.5
    uv0 = result.aovs["uv"][..., :2][covered]
    rendered_uv = result.aovs["traced_uv"][..., :2][covered]
    mirrored = bench.view_vector(60.0) * np.array([-1.0, 1.0, 1.0])
    view = _fitted_view(uv0, rendered_uv, result.aovs["traced_height"][covered], 60.0, mirrored)
    traced, normal = brick_trace.trace_bricks(uv0, view, depth=DEPTH, cell_steps=12, normals=True, **VALUES)
    differ = np.abs(rendered_uv - traced.uv).max(-1) > 1e-6
    assert differ.mean() <= 0.001, differ.sum()
    world = normal * np.array([-1.0, 1.0, 1.0], np.float32)  # T = −x, B = +y, N = +z
    assert np.abs(result.aovs["normal"][..., :3][covered][~differ] - world[~differ]).max() < 5e-5


def test_exact_tracing_builds_small_and_refuses_what_it_cannot_trace():
    def nodes(material):
        return sum(count_nodes(material.node_tree, recursive=True).values())

    def chain(name, **options):
        return nodes(brick_wall_material(name, depth=0.03, tracing="exact", early_out=False, bricks_x=4, bricks_y=8,
                                         **options))

    exact = chain("Exact")
    steps = nodes(brick_wall_material("Steps", depth=0.03, bricks_x=4, bricks_y=8))
    assert exact < steps / 2
    # Cycles' early-out adds per stop a shading of the brick and the hit there (stops 0 and 1 also
    # the shortcuts into the first and the second piece): fewer nodes than a stage per branch
    early_out = nodes(brick_wall_material("Early Out", depth=0.03, tracing="exact", bricks_x=4, bricks_y=8))
    stage = chain("One More", cell_steps=exact_cell_steps(0.03, {}) + 1) - exact
    branches = len(early_out_stops(exact_cell_steps(0.03, {}))) + 1
    assert 0 < early_out - exact < branches * stage, (exact, early_out, stage)
    for options, message in (({"bevel": 0.01}, "tracing='exact': bevel=0.01: the exact tracer allows only 0"),
                             ({"bake_size": 512}, "tracing='exact': it traces the procedural brick only"),
                             ({"tracing": "cones"}, "tracing='cones': allowed are 'steps', 'exact'"),
                             ({"cell_steps": 0}, "cell_steps=0: allowed is a whole number 1 to 64")):
        with pytest.raises(ValueError, match=message):
            brick_wall_material("Bad", **{"tracing": "exact", **options})
    assert "Bad" not in __import__("bpy").data.materials


def _fitted_view(uv0, rendered_uv, rendered_h, view_deg, nominal=None):
    """The tangent-space view the renderer used, fitted from traced_uv = uv0 + (h - 1)·p, near
    ``nominal`` (default: the view of ``view_deg`` on the plain plane)."""
    nominal = bench.view_vector(view_deg) if nominal is None else nominal
    down = (rendered_h < 0.99).astype(np.float64)
    assert down.sum() > 100
    drop = (rendered_h.astype(np.float64) - 1.0) * down
    p = (rendered_uv - uv0).astype(np.float64).T @ drop / (drop @ drop)
    assert np.allclose(p, DEPTH * nominal[:2] / nominal[2], rtol=2e-4, atol=0)
    xy = p / DEPTH
    return np.tile(np.append(xy, 1.0) / math.sqrt(1.0 + xy @ xy), (len(uv0), 1)).astype(np.float32)


@pytest.mark.osl
def test_osl_matches_the_numpy_reference():
    """OSL in Cycles (no AOVs there: each output is rendered as the emission in turn)."""
    from bumpkit.addon.osl_support import osl_source, script_node

    view_deg = 70.0
    plane = render.uv_plane(2.0)
    _, tree, emission = render.emission_material(obj=plane)
    node = script_node(tree, osl_source("brick_trace"), name="brick trace")
    osl_names = {"Depth": DEPTH, "CellSteps": 12, "BricksX": 4.0, "BricksY": 8.0, "Mortar": 0.125,
                 "HeightVariance": 0.2, "Tilt": 0.3, "Seed": 4}
    for key, value in osl_names.items():
        node.inputs[key].default_value = value
    uv = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uv.outputs["UV"], node.inputs["UV"])
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(node.outputs["Height"], combine.inputs[0])
    tree.links.new(node.outputs["Steps"], combine.inputs[1])
    render.camera_ortho(2.0, view_deg=view_deg, azimuth_deg=30.0)
    images = {}
    for what, socket in (("uv", uv.outputs["UV"]), ("traced", node.outputs["TracedUV"]),
                         ("height", combine.outputs[0]), ("normal", node.outputs["Normal"])):
        tree.links.new(socket, emission.inputs["Color"])
        result = render.render(osl=True, resolution=(48, 48))
        images[what], covered = result.combined[..., :3], result.alpha > 0.5
    uv0 = images["uv"][..., :2][covered]
    rendered_uv = images["traced"][..., :2][covered]
    rendered_h = images["height"][..., 0][covered]
    view = _fitted_view(uv0, rendered_uv, rendered_h, view_deg)
    traced, normal = brick_trace.trace_bricks(uv0, view, depth=DEPTH, cell_steps=12, normals=True, **VALUES)
    error = np.abs(rendered_uv - traced.uv).max(-1)
    differ = error > 1e-6
    assert differ.mean() <= 0.001, (differ.sum(), np.sort(error)[-5:])
    assert np.array_equal(images["height"][..., 1][covered][~differ], traced.steps[~differ])
    assert np.abs(images["normal"][covered][~differ] - normal[~differ]).max() < 5e-5


def test_sidebar_runs_exact_bricks_by_default_and_says_which_tracer_runs(addon):
    from bumpkit.addon import generators as gen

    plane = render.uv_plane(2.0)
    generator = gen.get("brick_wall")
    material, _ = gen.apply([plane], "brick_wall", {})
    assert material["bumpkit_note"].startswith("Tracing: exact bricks, 5 cell steps")
    tracers = [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and "Depth" in n.inputs]
    assert "Cell Steps" in tracers[0].outputs
    assert "Max Steps" not in generator.shown(generator.check({}))
    material, _ = gen.apply([plane], "brick_wall", {"Bevel": 0.01})
    assert material["bumpkit_note"] == "Tracing: steps (exact bricks need Bevel 0 and the procedural height)"
    assert "Max Steps" in generator.shown(generator.check({"Bevel": 0.01}))
    with pytest.raises(ValueError, match="Tracing='EXACT': bevel=0.01: the exact tracer allows only 0"):
        gen.apply([plane], "brick_wall", {"Tracing": "EXACT", "Bevel": 0.01})


def test_exact_wall_renders_finite_at_grazing_views_with_self_shadow(engine):
    """Both engines compile the exact tracer; no NaN from head-on to 89.9° (Cycles) / 80° (EEVEE),
    with self-shadow from the exact hit; bricks and mortar both show."""
    plane = render.uv_plane(2.0)
    brick_wall_material(obj=plane, depth=DEPTH, aovs=True, tracing="exact", self_shadow=True, shadow_steps=4,
                        **VALUES)
    render.sun((0.3, -0.4, -1.0))
    views = (0.0, 70.0, 89.9) if engine == "cycles" else (80.0,)
    for view_deg in views:
        render.camera_perspective(view_deg, azimuth_deg=30.0, distance=2.5, fov_deg=70.0)
        result = render.render(aovs={"brick_mask": "VALUE"}, engine=engine, resolution=(40, 40),
                               samples=4 if engine == "cycles" else 1)
        covered = result.alpha > 0.5
        assert nonfinite_pixels(result.combined) == (0, 0), view_deg
        mask = result.aovs["brick_mask"][covered]
        if view_deg < 80.0:
            assert (mask > 0.5).any() and (mask < 0.5).any(), view_deg


def test_cycles_stops_after_the_stage_of_the_hit_and_renders_the_one_chain_image():
    """Cycles' output is a tree of Mix Shaders, one per stop, its factor the stop's "Go" (stop 0:
    the hit in the piece the ray enters, before any stage); EEVEE's is the one chain. Rays that
    hit in every branch (stages 1 … past the last stop) render the same pixels as the one chain
    of all stages (early_out=False), self-shadow included where this Blender builds the tree
    with it (``scenes.early_out_self_shadow``)."""
    view_deg, steps = 70.0, 8
    deep = dict(bricks_x=8, bricks_y=16, mortar=0.25, tilt=0.6, height_variance=0.6, mortar_depth=0.9, seed=4)
    options = dict(depth=DEPTH, tracing="exact", cell_steps=steps, self_shadow=True, shadow_steps=3, **deep)
    stops = early_out_stops(steps)
    assert stops == (0, 1, 2, 3) and early_out_stops(steps, camera_rays_only=True) == (0, 1, 2)
    plane = sunlit_wall(view_deg)
    options["self_shadow"] = early_out_self_shadow(lambda: brick_wall_material("Wall", obj=plane, **options),
                                                   "exact brick", steps, 3)
    images = {}
    for early_out in (True, False):
        material = brick_wall_material(f"Wall {early_out}", obj=plane, early_out=early_out, **options)
        if early_out:  # the surface UV (an AOV that reads no stage, so it forces none)
            uv = material.node_tree.nodes.new("ShaderNodeUVMap")
            render.aov_output(material.node_tree, uv.outputs["UV"], "uv")
        result = render.render(resolution=(48, 48), aovs={"uv": "COLOR"} if early_out else None)
        images[early_out] = result.combined
        outputs = material_outputs(material)
        if not early_out:
            assert list(outputs) == ["ALL"]
            continue
        assert sorted(outputs) == ["CYCLES", "EEVEE"]
        assert outputs["EEVEE"].inputs["Surface"].links[0].from_node.bl_idname == "ShaderNodeBsdfPrincipled"
        mix, facs = outputs["CYCLES"].inputs["Surface"].links[0].from_node, []
        while mix.bl_idname == "ShaderNodeMixShader":
            facs.append(mix.inputs[0].links[0].from_socket.name)
            assert mix.inputs[1].links[0].from_node.bl_idname == "ShaderNodeBsdfPrincipled"
            mix = mix.inputs[2].links[0].from_node
        assert facs == [QUICK_GO, *(f"Go {k}" for k in stops)]
        assert mix == outputs["EEVEE"].inputs["Surface"].links[0].from_node  # the last stage's
        # where the rays hit: the numpy reference fed the rendered surface UVs (no AOV of the
        # material's own, so Cycles compiles the branches without forcing every stage)
        uv0 = result.aovs["uv"][..., :2][result.alpha > 0.5]
        view = np.tile(bench.view_vector(view_deg), (len(uv0), 1)).astype(np.float32)
        used = brick_trace.trace_bricks(uv0, view, depth=DEPTH, cell_steps=steps, **deep).steps
        assert set(used) >= set(range(1, stops[-1] + 3)), np.bincount(used)  # every branch, and the last
        # one runs more than one stage
    difference = np.abs(images[True] - images[False]).max(-1)
    assert difference.max() <= 1e-6, ((difference > 1e-6).sum(), difference.max())


def test_cycles_entry_shortcut_keeps_the_first_stage_hit_and_leaves_the_bottom_to_the_stages():
    """Where "Go 0" is 0 the shortcut's hit "UV 0" is the one chain's traced UV, up to float
    rounding, with brick tops that reach below height 0 (Height Variance + Tilt > 1): there the
    first stage hits the bottom, and the shortcut leaves those rays to the stages."""
    low = dict(bricks_x=4, bricks_y=8, mortar=0.125, tilt=1.0, height_variance=1.0, seed=4)
    plane = sunlit_wall(60.0)
    if early_out_self_shadow(lambda: brick_wall_material("Low", obj=plane, depth=DEPTH, tracing="exact",
                                                         cell_steps=12, **low), "exact brick", 12, 0) is None:
        return  # no early-out tree on this Blender (checked)
    material = brick_wall_material("Low", obj=plane, depth=DEPTH, tracing="exact", cell_steps=12, **low)
    tracer = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and "Go 0" in n.outputs)
    for output, aov in (("Go 0", "go"), ("UV 0", "entry_uv"), ("UV", "chain_uv"), ("Height", "chain_height")):
        render.aov_output(material.node_tree, tracer.outputs[output], aov)
    result = render.render(resolution=(48, 48), aovs={"go": "VALUE", "entry_uv": "COLOR", "chain_uv": "COLOR",
                                                     "chain_height": "VALUE"})
    covered = result.alpha > 0.5
    kept = covered & (result.aovs["go"] < 0.5)
    assert 0.2 < kept.sum() / covered.sum() < 1.0
    assert (result.aovs["chain_height"][covered & ~kept] == 0.0).any()  # bottom hits, left to the stages
    error = np.abs(result.aovs["entry_uv"][..., :2] - result.aovs["chain_uv"][..., :2]).max(-1)[kept]
    assert error.max() < 1e-6, (np.sort(error)[-5:], (error > 1e-6).sum())


def test_cycles_second_piece_shortcut_keeps_the_second_stage_hit_on_walls_and_planes():
    """Where "Go 0" is 1 and "Go 1" is 0 the second shortcut's hit (the piece after the entry
    piece, before any stage) is the one chain's: its "UV 1" the traced UV and its "Normal 1" the
    traced normal, up to float rounding, both on side walls (a horizontal normal) and on planes;
    it keeps every ray the first shortcut leaves that the chain's second stage hits, and no other."""
    plane = sunlit_wall(60.0)
    options = dict(depth=DEPTH, tracing="exact", cell_steps=8, **VALUES)
    if early_out_self_shadow(lambda: brick_wall_material("Second", obj=plane, **options),
                             "exact brick", 8, 0) is None:
        return  # no early-out tree on this Blender (checked)
    material = brick_wall_material("Second", obj=plane, **options)
    tracer = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and "Go 1" in n.outputs)
    geometry = material.node_tree.nodes.new("ShaderNodeNewGeometry")
    aovs = {"Go 0": "VALUE", "Go 1": "VALUE", "UV 1": "COLOR", "Normal 1": "COLOR", "UV": "COLOR", "Normal": "COLOR",
            "Cell Steps": "VALUE"}
    for output in aovs:
        render.aov_output(material.node_tree, tracer.outputs[output], output.lower().replace(" ", "_"))
    render.aov_output(material.node_tree, geometry.outputs["Normal"], "geometry")
    result = render.render(resolution=(64, 64), aovs={output.lower().replace(" ", "_"): kind
                                                      for output, kind in aovs.items()} | {"geometry": "COLOR"})
    covered = result.alpha > 0.5
    missed = covered & (result.aovs["go_0"] > 0.5)
    kept = missed & (result.aovs["go_1"] < 0.5)
    second_stage = missed & (result.aovs["cell_steps"] == 2.0)
    assert 0.02 < second_stage.sum() / covered.sum() < second_stage.sum() / missed.sum() < 0.9
    assert (kept == second_stage).all(), (kept.sum(), second_stage.sum())
    uv_error = np.abs(result.aovs["uv_1"][..., :2] - result.aovs["uv"][..., :2]).max(-1)[kept]
    normal_error = np.abs(result.aovs["normal_1"] - result.aovs["normal"]).max(-1)[kept]
    assert uv_error.max() < 1e-6 and normal_error.max() < 1e-5, (uv_error.max(), normal_error.max())
    facing = np.abs((result.aovs["normal_1"] * result.aovs["geometry"]).sum(-1))[kept]
    walls = facing < 1e-4
    assert 0.2 < walls.mean() < 0.9, walls.mean()  # side walls and planes


LOW = dict(bricks_x=4, bricks_y=8, mortar=0.125, tilt=1.0, height_variance=1.0, seed=4)


@pytest.mark.parametrize("values", [VALUES, LOW], ids=["bricks", "low tops"])
def test_cycles_quick_entry_test_keeps_only_first_stage_hits_and_leaves_a_few_to_go_0(values):
    """Where "Quick 0" is 0 (the ray at the entry piece's lowest height still inside the piece)
    the ray hits in the entry piece: the chain hits in its first stage, and "UV 0" and "Normal 0"
    are its traced UV and normal, up to float rounding, on brick tops and on the mortar's floor (a
    shallow wall, so that rays reach it), with tops that reach below height 0 also where the chain
    ends on the bottom there ("Go 0" is 0 there but on the bottom). It keeps most of the rays "Go
    0" keeps, not all."""
    plane = sunlit_wall(60.0)
    options = dict(depth=0.01, tracing="exact", cell_steps=12, **values)
    if early_out_self_shadow(lambda: brick_wall_material("Quick", obj=plane, **options), "exact brick", 12, 0) is None:
        return  # no early-out tree on this Blender (checked)
    material = brick_wall_material("Quick", obj=plane, **options)
    tracer = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and QUICK_GO in n.outputs)
    aovs = {QUICK_GO: "VALUE", "Go 0": "VALUE", "UV 0": "COLOR", "UV": "COLOR", "Height": "VALUE",
            "Cell Steps": "VALUE", "Normal 0": "COLOR", "Normal": "COLOR", "Mask 0": "VALUE"}
    names = {output: output.lower().replace(" ", "_") for output in aovs}
    for output, name in names.items():
        render.aov_output(material.node_tree, tracer.outputs[output], name)
    result = render.render(resolution=(48, 48), aovs={names[output]: kind for output, kind in aovs.items()})
    image = {output: result.aovs[name] for output, name in names.items()}
    covered = result.alpha > 0.5
    quick = covered & (image[QUICK_GO] < 0.5)
    kept = covered & (image["Go 0"] < 0.5)
    assert (image["Cell Steps"][quick] == 1.0).all()
    assert (image["Go 0"][quick & (image["Height"] > 0.0)] == 0.0).all()
    assert 0.5 < (quick & kept).sum() / kept.sum() < 1.0, ((quick & kept).sum(), kept.sum())
    error = np.abs(image["UV 0"][..., :2] - image["UV"][..., :2]).max(-1)[quick]
    assert error.max() < 1e-6, (np.sort(error)[-5:], (error > 1e-6).sum())
    normal = image["Normal 0"] / np.maximum(np.linalg.norm(image["Normal 0"], axis=-1, keepdims=True), 1e-30)
    normal_error = np.abs(normal - image["Normal"]).max(-1)[quick]
    assert normal_error.max() < 1e-5, (np.sort(normal_error)[-5:], (normal_error > 1e-5).sum())
    assert (image["Mask 0"][quick] == 0.0).any() and (image["Mask 0"][quick] == 1.0).any()
    if values is LOW:  # some of them end on the bottom, on the entry piece
        assert (image["Height"][quick] == 0.0).any()


def test_cycles_shortcuts_leave_an_entry_a_nudge_before_a_line_to_the_piece_past_it():
    """The shortcuts classify the entry itself, the stages a nudge ahead: a pixel whose entry lies
    within a nudge before a brick's start (u shifted there), seen so nearly head-on that the ray
    stays in that sliver down to the lowest brick top, meets the mortar's floor past the line in
    the first stage (the numpy reference says so; the shortcuts' tests keep a nudge's margin from
    the line), and the early-out tree renders the one chain's pixels there too."""
    # nearly head-on: the stage's first interval runs to the far side of the mortar past the line,
    # its midpoint past the line too, while the ray reaches the lowest brick top inside the sliver
    view_deg, depth, values = 0.1, DEPTH, dict(VALUES, tilt=0.05, height_variance=0.05)
    options = dict(depth=depth, tracing="exact", cell_steps=8, **values)
    plane = sunlit_wall(view_deg)
    if not early_out_self_shadow(lambda: brick_wall_material("Sliver", obj=plane, **options), "exact brick", 8, 0):
        return  # this Blender builds the one chain (checked)
    material = brick_wall_material("Sliver", obj=plane, **options)
    render.aov_output(material.node_tree, material.node_tree.nodes.new("ShaderNodeUVMap").outputs["UV"], "uv")
    uv = render.render(resolution=(48, 48), aovs={"uv": "COLOR"}).aovs["uv"][..., :2]
    # a pixel a fifth of the way into a brick row; u moved so that it lies half a nudge past the
    # start of its brick (the ray runs towards smaller u: the line lies ahead)
    cx, cy = values["bricks_x"], values["bricks_y"]
    row, column = 24, 24
    u, v = (float(c) for c in uv[row, column])
    y = v * cy
    y_pick = math.floor(y) + 0.2
    shift_v = (y_pick - y) / cy
    parity = math.floor(y_pick) % 2
    x = u * cx + parity * 0.5
    shift_u = (math.floor(x) + 0.5 * brick_trace.NUDGE - x) / cx
    layer = plane.data.uv_layers["UVMap"]
    coords = np.zeros(len(layer.data) * 2, np.float32)
    layer.data.foreach_get("uv", coords)
    coords[0::2] += shift_u
    coords[1::2] += shift_v
    layer.data.foreach_set("uv", coords)
    entry = uv[row, column] + np.float32([shift_u, shift_v])
    view = bench.view_vector(view_deg)[None].astype(np.float32)
    hit = brick_trace.trace_bricks(entry[None].astype(np.float32), view, depth=depth, cell_steps=8, **values)
    on_brick = core.brick_field(entry[:1], entry[1:], **values)["mask"][0]
    mortar_floor = 1.0 - core.DEFAULTS["mortar_depth"]
    assert (on_brick, float(hit.height[0]), int(hit.steps[0])) == (1.0, mortar_floor, 1)  # the stage's mortar
    _tree_renders_the_one_chain_image(plane, "Sliver", options)


def _tree_renders_the_one_chain_image(plane, name, options):
    """Where this Blender builds Cycles' early-out tree of ``options``: assert that it renders
    the one chain's pixels and return the tracer group node of a third material "``name`` Go"
    (None where it builds the one chain)."""
    if not early_out_self_shadow(lambda: brick_wall_material(name, obj=plane, **options), "exact brick",
                                 options["cell_steps"], 0):
        return None
    images = {}
    for early_out in (True, False):
        brick_wall_material(f"{name} {early_out}", obj=plane, early_out=early_out, **options)
        images[early_out] = render.render(resolution=(48, 48)).combined
    difference = np.abs(images[True] - images[False]).max(-1)
    assert difference.max() <= 1e-6, ((difference > 1e-6).sum(), difference.max())
    material = brick_wall_material(f"{name} Go", obj=plane, **options)
    return next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and "Go 0" in n.outputs)


@pytest.mark.parametrize("azimuth_deg", [30.0, 210.0])
def test_cycles_entry_shortcut_renders_the_one_chain_image_across_a_cut_tile_border(azimuth_deg):
    """Stop 0 keeps the hit on the entry piece's plane where it lies inside the piece's rectangle
    (cut by the tile border where a count is fractional) and shades it from the piece's id and
    mask: Cycles' early-out renders the one chain's pixels with fractional counts, rays running
    either way, and most rays stop there ("Go 0" is 0)."""
    view_deg = 70.0
    cut = dict(bricks_x=2.5, bricks_y=3.5, mortar=0.2, tilt=0.3, height_variance=0.2, seed=4)
    options = dict(depth=0.15, tracing="exact", cell_steps=12, **cut)
    plane = sunlit_wall(view_deg, azimuth_deg)
    tracer = _tree_renders_the_one_chain_image(plane, "Cut", options)
    if tracer is None:
        return  # this Blender builds the one chain (checked)
    render.aov_output(tracer.id_data, tracer.outputs["Go 0"], "go")
    go = render.render(resolution=(48, 48), aovs={"go": "VALUE"}).aovs["go"]
    assert 0.0 < go.mean() < 0.5, go.mean()


def test_cycles_shortcuts_read_the_bitangent_sign_of_a_mirrored_uv_island():
    """The shortcuts every pixel runs in Cycles take the bitangent from the attribute
    "tangent_sign" instead of a Normal Map node: on a UV island mirrored in u (sign −1) the
    early-out tree still renders the one chain's pixels, and where "Go 0" is 0 its "UV 0" is the
    chain's traced UV."""
    options = dict(depth=DEPTH, tracing="exact", cell_steps=12, **VALUES)
    plane = sunlit_wall(60.0)
    mirror_u(plane)
    _assert_tree_and_entry_keep_the_one_chain(plane, "Mirrored", options)


def test_cycles_shortcuts_and_stages_share_the_tangent_frame_of_a_stretched_wall():
    """The shortcuts' frame (``sign · N × T``, the sign from "tangent_sign") and the stages'
    (``pom._tangent_frame``: the same product, the sign from a Normal Map probe) are one frame, also
    on a wall stretched 12:1 along V, where the Normal Map node's own bitangent leans onto the
    normal: the early-out tree renders the one chain's pixels and "UV 0" is the chain's traced UV."""
    options = dict(depth=DEPTH, tracing="exact", cell_steps=12, **VALUES)
    plane = sunlit_wall(60.0)
    plane.scale = (1.0, 12.0, 1.0)
    _assert_tree_and_entry_keep_the_one_chain(plane, "Stretched", options)


def _assert_tree_and_entry_keep_the_one_chain(plane, name, options):
    """The early-out tree renders the one chain's pixels (where this Blender builds it), most
    rays stop at stop 0, and there "UV 0" is the chain's traced UV up to float rounding."""
    tracer = _tree_renders_the_one_chain_image(plane, name, options)
    if tracer is None:
        return  # this Blender builds the one chain (checked)
    for output, aov in (("Go 0", "go"), ("UV 0", "entry_uv"), ("UV", "chain_uv")):
        render.aov_output(tracer.id_data, tracer.outputs[output], aov)
    result = render.render(resolution=(48, 48), aovs={"go": "VALUE", "entry_uv": "COLOR", "chain_uv": "COLOR"})
    kept = (result.alpha > 0.5) & (result.aovs["go"] < 0.5)
    assert kept.sum() > 0.5 * (result.alpha > 0.5).sum()
    error = np.abs(result.aovs["entry_uv"][..., :2] - result.aovs["chain_uv"][..., :2]).max(-1)[kept]
    assert error.max() < 1e-6, (np.sort(error)[-5:], (error > 1e-6).sum())
