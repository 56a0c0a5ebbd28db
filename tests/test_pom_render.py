# SPDX-License-Identifier: GPL-3.0-or-later
"""Golden exact-mode tests of the tracer: node group (Cycles, EEVEE) and OSL against numpy.

One render holds every case at every view angle: a column of planes per case (each case
its own material), a row per view angle 0°, 45°, 70°, 85°. The orthographic camera looks
straight down; a plane of view angle θ is turned by θ about its X axis and stretched by
1/cos θ along V so that all rows are equally tall (in UV depth units the stretch does not
change the tangent-space view). EEVEE compiles each material once for all angles.
Every pixel is compared with ``core.pom.trace`` on the same pixel-centre ray. Near-tie rule:
a pixel may differ only if the reference itself moves beyond the tolerance when its ray is
nudged by float-rounding size (a sample landing a hair above or below the surface or on a
hard edge of the relief); at most ``TIE_SHARE`` of the pixels may be such.
"""

import math

import numpy as np

from bumpkit import render
from bumpkit.addon.bench.pom import ortho_rays, plane_hits, tangent_frame
from bumpkit.addon.core import normals as core_normals
from bumpkit.addon.core import pom as core
from bumpkit.node_groups import pom as builder
from bumpkit.addon import osl_support
from scenes import mirror_u, plane_grid

VIEWS = (0.0, 45.0, 70.0, 85.0)
TILE = 32            # pixels per plane
WIDTH, HEIGHT = 1.8, 1.8
SPACING = 2.0
LIGHT = np.array([0.6, 0.3, 0.75])
TIE_SHARE = 0.005
UV_TOL = 1e-4

# name: tracer options (build time) and sockets; every refinement, several step counts
CASES = {
    "none8": dict(build=dict(max_steps=8, refinement="none"), sockets={"Min Steps": 8}),
    # spare stages halve the bracket in the node graph (the OSL loop stops early instead)
    "pom4-16-halve": dict(build=dict(max_steps=16, refinement="pom", spare_stages="halve"), sockets={"Min Steps": 4}),
    "binary8k5": dict(build=dict(max_steps=8, refinement="binary", refine_steps=5), sockets={"Min Steps": 8}),
    "secant32k3-mid": dict(build=dict(max_steps=32, refinement="secant", refine_steps=3),
                           sockets={"Min Steps": 8, "Reference": 0.5}),
    "mirror-clamp-shadow-normal": dict(build=dict(max_steps=12, refinement="pom", clamp_uv=True, shadow_steps=6,
                                                  normal_scheme=4),
                                       sockets={"Min Steps": 6, "Depth": 0.08}, mirror=True),
}
OSL_REFINEMENT = {"none": 0, "pom": 1, "binary": 2, "secant": 3}


def _split(tree, socket, name):
    """AOVs ``name``_hi = floor(x·256)/256 and ``name``_lo = (x - hi)·256: each exact in half floats."""
    def vm(op, a, b):
        node = tree.nodes.new("ShaderNodeVectorMath")
        node.operation = op
        for value, sock in zip((a, b), node.inputs):
            if isinstance(value, float):
                sock.default_value = (value,) * 3
            else:
                tree.links.new(value, sock)
        return node.outputs[0]

    hi = vm("DIVIDE", vm("FLOOR", vm("MULTIPLY", socket, 256.0), 0.0), 256.0)
    lo = vm("MULTIPLY", vm("SUBTRACT", socket, hi), 256.0)
    render.aov_output(tree, hi, f"{name}_hi")
    render.aov_output(tree, lo, f"{name}_lo")


def build_scene(*, osl=False):
    """A row of case planes per view angle; returns [(case index, case, plane, view)].

    The camera looks straight down; a plane of view angle θ is turned by θ about its X axis
    and stretched by 1/cos θ along its V, so it covers the same image rows at every angle.
    """
    height = builder.demo_height_group()
    planes = []
    for index, (name, case) in enumerate(CASES.items()):
        x = (index - (len(CASES) - 1) / 2) * SPACING
        material, tree, emission = render.emission_material(name)
        for row, view in enumerate(VIEWS):
            y = ((len(VIEWS) - 1) / 2 - row) * SPACING
            plane = render.uv_plane(size=(WIDTH, HEIGHT), name=f"{name} {view:g}", location=(x, y, 0.0))
            plane.rotation_euler = (math.radians(view), 0.0, 0.0)
            plane.scale = (1.0, 1.0 / math.cos(math.radians(view)), 1.0)
            if case.get("mirror"):
                mirror_u(plane)
            plane.data.materials.append(material)
            planes.append((index, case, plane, view))
        opts = case["build"]
        uvmap = tree.nodes.new("ShaderNodeUVMap")
        uvmap.uv_map = "UVMap"
        # the shading frame as Cycles stores it (5.x packs normals: ~1.5e-5 off, which matters at 85°)
        tangent = tree.nodes.new("ShaderNodeTangent")
        tangent.direction_type, tangent.uv_map = "UV_MAP", "UVMap"
        render.aov_output(tree, tangent.outputs["Tangent"], "frame_t")
        render.aov_output(tree, tree.nodes.new("ShaderNodeNewGeometry").outputs["Normal"], "frame_n")
        if osl:
            osl_support.ensure_oslquery_path()  # Cycles compiles on assignment too
            source = builder.osl_source("demo")
            node = osl_support.script_node(tree, source, name="pom", text_name="pom demo")
            tree.links.new(uvmap.outputs["UV"], node.inputs["UV"])
            sockets = {"MaxSteps": opts["max_steps"], "MinSteps": case["sockets"].get("Min Steps", 8),
                       "Refinement": OSL_REFINEMENT[opts["refinement"]], "RefineSteps": opts.get("refine_steps", 0),
                       "ClampUV": int(opts.get("clamp_uv", False)), "ShadowSteps": opts.get("shadow_steps", 0),
                       "Reference": case["sockets"].get("Reference", 1.0), "Depth": case["sockets"].get("Depth", 0.05)}
            for key, value in sockets.items():
                node.inputs[key].default_value = value
            node.inputs["LightDirection"].default_value = LIGHT
            node.inputs["NormalScheme"].default_value = str(opts.get("normal_scheme") or "none")
            comb = tree.nodes.new("ShaderNodeCombineXYZ")
            sep = tree.nodes.new("ShaderNodeSeparateXYZ")
            tree.links.new(node.outputs["TracedUV"], sep.inputs[0])
            tree.links.new(sep.outputs[0], comb.inputs[0])
            tree.links.new(sep.outputs[1], comb.inputs[1])
            # blue: height, or the shadow factor where there is one
            tree.links.new(node.outputs["Shadow" if opts.get("shadow_steps") else "Height"], comb.inputs[2])
            tree.links.new(comb.outputs[0], emission.inputs["Color"])
        else:
            group = builder.ensure(height, name=f"POM {name}", **opts)
            node = builder.node(tree, group)
            for key, value in case["sockets"].items():
                node.inputs[key].default_value = value
            if "Light Direction" in node.inputs:
                node.inputs["Light Direction"].default_value = LIGHT
            tree.links.new(node.outputs["UV"], emission.inputs["Color"])
            _split(tree, node.outputs["UV"], "uv")
            render.aov_output(tree, node.outputs["Height"], "h")
            render.aov_output(tree, node.outputs["Shadow"], "sh")
            render.aov_output(tree, node.outputs["Alpha"], "al")
            if "Normal" in node.outputs:
                render.aov_output(tree, node.outputs["Normal"], "nrm")
    return planes


def reference(planes, camera, resolution, *, nudge=(0.0, 0.0, 0.0), frame=None, osl=False):
    """numpy outputs per pixel: dict of (H, W[, 3]) arrays, NaN where no plane; + the case index.

    ``frame``: the rendered (tangent, normal) AOVs (H, W, 3) to trace in Blender's own shading
    frame (Cycles); ``osl``: the OSL frame (dP/du made perpendicular to that normal).
    """
    w, h = resolution
    origins, direction, back = ortho_rays(camera, w, h)
    out = {"uv": np.full((h, w, 2), np.nan), "h": np.full((h, w), np.nan), "sh": np.full((h, w), np.nan),
           "al": np.full((h, w), np.nan), "nrm": np.full((h, w, 3), np.nan),
           "case": np.full((h, w), -1), "clear": np.ones((h, w), bool)}
    shading = frame
    for index, case, plane, _ in planes:
        mirror = bool(case.get("mirror"))
        uv, covered, clear = plane_hits(origins, direction, plane, (WIDTH, HEIGHT), mirror_u=mirror)
        frame = tangent_frame(plane, mirror_u=mirror)
        sel = covered
        out["clear"][covered & ~clear] = False
        uv0 = uv[sel] + nudge[0]
        t, b, n = (np.broadcast_to(v, (len(uv0), 3)) for v in frame[:3])
        if shading is not None:
            n = shading[1][sel].astype(np.float64)
            t = t - n * (t * n).sum(-1, keepdims=True) if osl else shading[0][sel].astype(np.float64)
            t = t / np.linalg.norm(t, axis=-1, keepdims=True)
            side = np.sign((np.cross(n, t) * frame[1]).sum(-1, keepdims=True))
            b = np.cross(n, t) * side

        def local(vector):
            return np.stack([(vector * t).sum(-1), (vector * b).sum(-1), (vector * n).sum(-1)], -1)

        e = local(np.broadcast_to(back, (len(uv0), 3))) + np.array([nudge[1], nudge[2], 0.0])
        e = e / np.linalg.norm(e, axis=-1, keepdims=True)
        opts, sockets = case["build"], case["sockets"]
        light = local(np.broadcast_to(LIGHT, (len(uv0), 3))) if opts.get("shadow_steps") else None
        clamp = opts.get("clamp_uv", False)
        result = core.trace(core.demo_height, uv0, e, depth=sockets.get("Depth", 0.05),
                            reference=sockets.get("Reference", 1.0), min_steps=sockets["Min Steps"],
                            max_steps=opts["max_steps"], refinement=opts["refinement"],
                            refine_steps=opts.get("refine_steps", 0), clamp_uv=clamp, light=light,
                            shadow_steps=opts.get("shadow_steps", 0),
                            spare_stages="freeze" if osl else opts.get("spare_stages", "freeze"))
        out["uv"][sel], out["h"][sel], out["sh"][sel], out["al"][sel] = result.uv, result.height, result.shadow, result.alpha
        out["case"][sel] = index
        if opts.get("normal_scheme"):
            def sample(p):
                return core.demo_height(np.clip(p, 0, 1) if clamp else p)

            tangent_normal = core_normals.normal_at(sample, result.uv, scheme=opts["normal_scheme"], texel=(1 / 256, 1 / 256),
                                           strength=sockets.get("Depth", 0.05)).astype(np.float64)
            world = tangent_normal[:, :1] * t + tangent_normal[:, 1:2] * b + tangent_normal[:, 2:] * n
            out["nrm"][sel] = world / np.linalg.norm(world, axis=-1, keepdims=True)
    return out


def near_ties(planes, camera, resolution, base, **frame):
    """Pixels whose reference moves beyond the tolerances when the ray is nudged by ~1e-6."""
    unstable = np.zeros(base["h"].shape, bool)
    eps, tilt = 2e-6, 1e-5
    for su, se in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        other = reference(planes, camera, resolution, nudge=(su * eps, se * tilt, -se * tilt), **frame)
        for key, tol in (("uv", UV_TOL / 2), ("h", UV_TOL / 2), ("sh", 1e-3), ("al", 0.5)):
            diff = np.abs(np.nan_to_num(other[key]) - np.nan_to_num(base[key]))
            unstable |= (diff.max(-1) if diff.ndim == 3 else diff) > tol
        angle = core_normals.angle_deg(np.nan_to_num(other["nrm"], nan=1.0), np.nan_to_num(base["nrm"], nan=1.0))
        unstable |= angle > 0.02
    return unstable


def render_views(engine, osl=False):
    """One render of every case at every view angle; returns (result, reference, near-ties, view map)."""
    planes = build_scene(osl=osl)
    resolution = (TILE * len(CASES), TILE * len(VIEWS))
    camera = render.camera_ortho(scale=SPACING * len(CASES), distance=50.0)
    frame_aovs = {"frame_t": "COLOR", "frame_n": "COLOR"}
    aovs = {} if osl else {"uv_hi": "COLOR", "uv_lo": "COLOR", "h": "VALUE", "sh": "VALUE", "al": "VALUE",
                           "nrm": "COLOR", **frame_aovs}
    result = render.render(aovs=aovs, engine=engine, osl=osl, resolution=resolution)
    if osl:  # OSL has no AOVs: a second render emits the Normal output
        for material in {plane.data.materials[0] for _, _, plane, _ in planes}:
            tree = material.node_tree
            script = tree.nodes["pom"]
            emission = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission")
            tree.links.new(script.outputs["Normal"], emission.inputs["Color"])
        result.aovs["nrm"] = render.render(engine=engine, osl=True, resolution=resolution).rgb.copy()
    frame = None
    if engine == "cycles":  # AOVs are SVM only: an SVM render of the same scene gives the frame
        passes = result.aovs if not osl else render.render(aovs=frame_aovs, resolution=resolution).aovs
        frame = (passes["frame_t"], passes["frame_n"])
    bpy_update()
    expected = reference(planes, camera, resolution, frame=frame, osl=osl)
    ties = near_ties(planes, camera, resolution, expected, frame=frame, osl=osl)
    rows = np.repeat(np.array(VIEWS), TILE)[:, None]
    return [(view, result, expected, ties & (rows == view), rows == view) for view in VIEWS]


def bpy_update():
    import bpy

    bpy.context.view_layer.update()


def _check(name, actual, expected, tol, ties, mask, report):
    diff = np.abs(actual - expected)
    if diff.ndim == 3:
        diff = diff.max(-1)
    bad = mask & ~(diff <= tol)  # NaN counts as bad
    untied = bad & ~ties
    report.append(f"{name}: max {np.nanmax(np.where(mask & ~bad, diff, 0)):.2e}, {bad.sum()} off ({untied.sum()} not near-ties)")
    assert not untied.any(), (f"{name}: {untied.sum()} pixels beyond {tol:g} that are not near-ties, "
                              f"worst {diff[untied].max():.3g}")
    return bad


def _check_normal(view, actual, expected, ties, mask, tol_deg, report):
    has_normal = mask & np.isfinite(expected["nrm"]).all(-1)
    angle = core_normals.angle_deg(actual, np.nan_to_num(expected["nrm"]))
    off = has_normal & ~(angle <= tol_deg)
    assert not (off & ~ties).any(), f"{view:g}° normal: {(off & ~ties).sum()} pixels off, worst {angle[off & ~ties].max():.3g}°"
    report.append(f"{view:g}° normal: max {angle[has_normal & ~off].max():.3g}°, {off.sum()} off")
    return off


def _compare(engine, results, *, osl=False):
    report = []
    half = engine == "eevee"
    total_bad, total = 0, 0
    for view, result, expected, ties, rows in results:
        mask = (expected["case"] >= 0) & expected["clear"] & rows
        assert np.isfinite(result.combined).all(), f"view {view}: non-finite pixels"
        covered = (expected["case"] >= 0) & expected["clear"]
        assert (result.alpha[covered] == 1.0).all() and (result.alpha[expected["case"] < 0] == 0).all()
        if osl:
            uv = result.combined[..., :2]
            blue = result.combined[..., 2]
            has_shadow = np.isin(expected["case"], [i for i, c in enumerate(CASES.values()) if c["build"].get("shadow_steps")])
            bad = _check(f"{view:g}° uv", uv, expected["uv"], UV_TOL, ties, mask, report)
            bad |= _check(f"{view:g}° h", blue, expected["h"], UV_TOL, ties, mask & ~has_shadow, report)
            bad |= _check(f"{view:g}° shadow", blue, expected["sh"], 1e-3, ties, mask & has_shadow, report)
            bad |= _check_normal(view, result.aovs["nrm"], expected, ties, mask, 0.05, report)
        else:
            aov = result.aovs
            uv = (aov["uv_hi"] + aov["uv_lo"] / 256.0)[..., :2]
            bad = _check(f"{view:g}° uv", uv, expected["uv"], UV_TOL, ties, mask, report)
            bad |= _check(f"{view:g}° h", aov["h"], expected["h"], 2.0**-11 + UV_TOL if half else UV_TOL, ties, mask, report)
            bad |= _check(f"{view:g}° shadow", aov["sh"], expected["sh"], 1e-3, ties, mask, report)
            bad |= _check(f"{view:g}° alpha", aov["al"], expected["al"], 0.0, ties, mask, report)
            # the 0.05° in both engines: half floats carry a unit vector to ~3e-4 per
            # component (about 0.03°), measured at most 0.022° here
            bad |= _check_normal(view, aov["nrm"], expected, ties, mask, 0.05, report)
        total_bad += int(bad.sum())
        total += int(mask.sum())
    print("\n".join(report))
    assert total_bad <= TIE_SHARE * total, f"{total_bad} of {total} pixels are near-ties (allowed {TIE_SHARE:.1%})"


def test_node_group_matches_numpy(engine):
    results = render_views(engine)
    _compare(engine, results)


def test_osl_matches_numpy():
    results = render_views("cycles", osl=True)
    _compare("cycles", results, osl=True)


def test_the_halving_case_is_told_apart_from_a_frozen_graph():
    """The "halve" case's reference differs from the frozen one beyond UV_TOL on oblique views,
    so the golden test above does check that the spare stages refine."""
    case = CASES["pom4-16-halve"]
    opts = {k: v for k, v in case["build"].items() if k != "spare_stages"}
    uv0 = np.random.default_rng(3).random((2000, 2)).astype(np.float32)
    for view in VIEWS[1:]:
        t = math.radians(view)
        e = np.tile([0.0, -math.sin(t), math.cos(t)], (len(uv0), 1)).astype(np.float32)
        kwargs = dict(min_steps=case["sockets"]["Min Steps"], max_steps=opts["max_steps"], refinement=opts["refinement"])
        frozen = core.trace(core.demo_height, uv0, e, **kwargs)
        halved = core.trace(core.demo_height, uv0, e, spare_stages="halve", **kwargs)
        assert (np.abs(frozen.uv - halved.uv).max(-1) > UV_TOL).mean() > 0.005, view


def test_self_shadow_follows_a_sun_and_a_point_light(engine):
    """Relief self-shadowing driven by light objects (lights.drive_light_direction), head-on:
    the shadow factor of every pixel against numpy with the same light vector, the sun's one
    direction on the left plane and, on the right, the direction from each shading point to a
    point light low over it (so the shadows fan out from under the light)."""
    import bpy

    from bumpkit.node_groups.lights import drive_light_direction

    size, depth, steps = 32, 0.1, 8
    sun_rays = np.array([0.9, -0.2, -0.2])  # low, so the relief shades a good share
    point_position = np.array([0.5, 0.0, 0.1])  # low over the centre of the right plane
    point = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    bpy.context.scene.collection.objects.link(point)
    point.location = tuple(point_position)
    group = builder.ensure(builder.demo_height_group(), name="POM lit", max_steps=8, refinement="pom",
                                     shadow_steps=steps)
    planes = plane_grid(["Sun lit", "Point lit"])
    for p, (plane, light) in enumerate(zip(planes, (render.sun(tuple(sun_rays)), point))):
        material, tree, emission = render.emission_material(f"lit {p}", obj=plane)
        node = builder.node(tree, group)
        node.inputs["Depth"].default_value = depth
        drive_light_direction(node.inputs["Light Direction"], light)
        tree.links.new(node.outputs["Shadow"], emission.inputs["Color"])
    bpy.context.scene.frame_set(1)  # drivers evaluate on a frame change
    shadow = render.render(resolution=(2 * size, size), engine=engine).rgb[..., 0]
    u = (np.arange(size) + 0.5) / size
    uv = np.stack(np.meshgrid(u, u[::-1]), -1).reshape(-1, 2).astype(np.float32)
    position = np.concatenate([uv - [0.0, 0.5], np.zeros((len(uv), 1))], -1)  # on the right plane
    lights = (np.broadcast_to(-sun_rays, (len(uv), 3)), point_position - position)  # tangent = world here
    head_on = np.broadcast_to(np.float32([0.0, 0.0, 1.0]), (len(uv), 3))
    for p, light in enumerate(lights):
        expected = core.trace(core.demo_height, uv, head_on, depth=depth, min_steps=8, max_steps=8,
                              refinement="pom", light=light.astype(np.float32), shadow_steps=steps).shadow
        actual = shadow[:, p * size:(p + 1) * size].reshape(-1)
        assert (expected < 0.5).mean() > 0.05, "the relief casts shadows at this light"
        error = np.abs(actual - expected)
        assert np.all(error <= 1e-3), f"{engine} {'sun point'.split()[p]}: worst {error.max():.3g}, {(error > 1e-3).sum()} pixels off"
