# SPDX-License-Identifier: GPL-3.0-or-later
"""The POM node group: what it builds for which options, reuse, height sources, scene units,
LOD and the stiff cases, rendered in exact mode and compared with the numpy tracer."""

import math

import bpy
from mathutils import Matrix, Vector
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import osl_support
from bumpkit.addon.compat import separate_xyz_holds_unread_outputs
from bumpkit.addon.bench.pom import ortho_rays, plane_hits
from bumpkit.addon.core import pom as core
from bumpkit.node_groups import pom as builder
from bumpkit.node_groups.graph import count_nodes
from scenes import plane_grid

SIZE = 1.8


def own(group):
    return count_nodes(group, recursive=False)


def total(counts):
    return sum(counts.values())


# what gets built ---------------------------------------------------------------------------------
def test_node_counts_grow_with_the_options_and_only_with_them():
    height = builder.demo_height_group()

    def build(name, **options):
        return own(builder.ensure(height, name=name, **options))

    base = build("a", max_steps=8, refinement="none")
    more = build("b", max_steps=16, refinement="none")
    # N steps → N stages: each stage is 7 nodes, one of them a height read
    assert total(more) - total(base) == 8 * 7
    assert more["ShaderNodeGroup"] - base["ShaderNodeGroup"] == 8
    assert base["ShaderNodeGroup"] == 8 + 1  # the start sample and one per stage
    for absent in ("ShaderNodeVectorTransform", "ShaderNodeCameraData"):
        assert absent not in base
    # spare stages that halve the bracket: 17 nodes a stage, still one height read
    halve8, halve16 = (build(f"h{m}", max_steps=m, refinement="none", spare_stages="halve") for m in (8, 16))
    assert total(halve16) - total(halve8) == 8 * 17
    assert halve8["ShaderNodeGroup"] == base["ShaderNodeGroup"] and halve16["ShaderNodeGroup"] == more["ShaderNodeGroup"]

    reads = {"pom": 1, "binary": 5, "secant": 1 + 5}
    for refinement, extra in reads.items():
        counts = build(refinement, max_steps=8, refinement=refinement, refine_steps=5)
        assert counts["ShaderNodeGroup"] - base["ShaderNodeGroup"] == extra, refinement
    binary3, binary5 = build("b3", max_steps=8, refinement="binary", refine_steps=3), build("binary", max_steps=8, refinement="binary", refine_steps=5)
    assert total(binary5) - total(binary3) == 2 * 9  # a halving: UV, read, compare, halve, step
    # refine_steps does not matter without a search that uses it
    assert build("pomk", max_steps=8, refinement="pom", refine_steps=9) == build("pom0", max_steps=8, refinement="pom")

    shadow = build("s", max_steps=8, refinement="none", shadow_steps=6)
    assert shadow["ShaderNodeGroup"] - base["ShaderNodeGroup"] == 6
    normal = build("n", max_steps=8, refinement="none", normal_scheme=4)
    assert normal["ShaderNodeGroup"] - base["ShaderNodeGroup"] == 5
    scene = build("sc", max_steps=8, refinement="none", depth_units="SCENE")
    assert scene["ShaderNodeVectorTransform"] == 2
    lod = build("l", max_steps=8, refinement="none", lod=True)
    assert lod["ShaderNodeCameraData"] == 1
    clamp = build("c", max_steps=8, refinement="none", clamp_uv=True)
    alpha_reads = 2 if separate_xyz_holds_unread_outputs() else 0  # before 5.2 the alpha's u and v: dot products
    assert clamp["ShaderNodeVectorMath"] - base["ShaderNodeVectorMath"] == 2 * 9 + 2 + alpha_reads  # clamp per read, alpha


def test_sockets_follow_the_options():
    height = builder.demo_height_group()
    plain = builder.ensure(height, name="plain", max_steps=4)
    names = {s.name for s in plain.interface.items_tree if s.in_out == "INPUT"}
    assert names == {"UV", "Depth", "Reference", "Min Steps"}
    full = builder.ensure(height, name="full", max_steps=4, shadow_steps=2, lod=True, normal_scheme=2,
                                    depth_units="SCENE")
    names = {s.name for s in full.interface.items_tree if s.in_out == "INPUT"}
    assert {"Light Direction", "Shadow Sharpness", "LOD Start", "LOD Length", "Texel U", "Tile Size U"} <= names
    outputs = [s.name for s in full.interface.items_tree if s.in_out == "OUTPUT"]
    assert outputs == ["UV", "Height", "Depth", "Normal", "Shadow", "Alpha"]
    depth = next(s for s in full.interface.items_tree if s.name == "Depth" and s.in_out == "INPUT")
    assert (depth.default_value, depth.min_value, depth.max_value) == pytest.approx((0.05, 0.0, 10.0))


def test_same_options_reuse_the_group_and_changed_ones_rebuild_it_in_place():
    height = builder.demo_height_group()
    first = builder.ensure(height, max_steps=8)
    material, tree, _ = render.emission_material("user")
    node = builder.node(tree, first)
    assert builder.ensure(height, max_steps=8) is first
    rebuilt = builder.ensure(height, max_steps=12, refinement="binary")
    assert rebuilt.name == builder.GROUP_NAME and node.node_tree == rebuilt
    assert not any(g.name.startswith(builder.GROUP_NAME + ".") for g in bpy.data.node_groups)


def test_bad_options_and_sources_are_refused():
    height = builder.demo_height_group()
    with pytest.raises(ValueError, match="refinement='relief'"):
        builder.ensure(height, refinement="relief")
    with pytest.raises(ValueError, match="max_steps=0"):
        builder.ensure(height, max_steps=0)
    with pytest.raises(ValueError, match="spare_stages='refine': allowed are freeze, halve"):
        builder.ensure(height, spare_stages="refine")
    with pytest.raises(ValueError, match="depth_units='mm'"):
        builder.ensure(height, depth_units="mm")
    with pytest.raises(ValueError, match="scheme=3"):
        builder.ensure(height, normal_scheme=3)
    wrong = bpy.data.node_groups.new("wrong", "ShaderNodeTree")
    with pytest.raises(ValueError, match="height_group='wrong'"):
        builder.ensure(wrong)
    with pytest.raises(ValueError, match="height=3"):
        builder.ensure(3)
    assert builder.GROUP_NAME not in bpy.data.node_groups  # nothing half-built


def test_a_mesh_without_the_uv_map_gets_a_clear_message():
    plane = render.uv_plane()
    assert builder.check_uv_map(plane, "UVMap") == "UVMap"
    with pytest.raises(ValueError, match=r"uv_map='Detail': object 'Plane' has no such UV map \(it has 'UVMap'\)"):
        builder.check_uv_map(plane, "Detail")
    assert builder.check_uv_map(plane, "") == ""  # the active render UV map, whatever its name
    plane.data.uv_layers.remove(plane.data.uv_layers["UVMap"])
    with pytest.raises(ValueError, match=r"uv_map='': object 'Plane' has no UV map at all"):
        builder.check_uv_map(plane, "")


# rendered cases -------------------------------------------------------------------------------------
def _image(name, pixels, *, float_buffer):
    rows, cols = pixels.shape
    image = bpy.data.images.new(name, cols, rows, alpha=False, float_buffer=float_buffer)
    image.colorspace_settings.name = "Non-Color"
    rgba = np.ones((rows, cols, 4), np.float32)
    rgba[..., :3] = pixels[::-1, :, None]  # Blender's rows start at the bottom
    image.pixels.foreach_set(rgba.ravel())
    stored = np.zeros(rows * cols * 4, np.float32)
    image.pixels.foreach_get(stored)
    return image, stored.reshape(rows, cols, 4)[::-1, :, 0].copy()  # what the shader reads


def _plane(name, x, *, y=0.0, material=None, size=SIZE):
    """A ``uv_plane`` of ``size`` (a number: square; or (width, height)) at (x, y, 0)."""
    plane = render.uv_plane(size=size, name=name, location=(x, y, 0.0))
    if material is not None:
        plane.data.materials.append(material)
    return plane


def _pom_material(name, group, sockets=None, *, uv_offset=None, uv_map="UVMap"):
    material, tree, emission = render.emission_material(name)
    node = builder.node(tree, group, uv_map=uv_map)
    if uv_offset is not None:
        add = tree.nodes.new("ShaderNodeVectorMath")
        add.inputs[1].default_value = uv_offset
        tree.links.new(node.inputs["UV"].links[0].from_socket, add.inputs[0])
        tree.links.new(add.outputs[0], node.inputs["UV"])
    for key, value in (sockets or {}).items():
        node.inputs[key].default_value = value
    traced = node.outputs["UV"]
    if uv_offset is not None:  # the traced UV back near the tile: EEVEE's half-float passes end at 65504
        back = tree.nodes.new("ShaderNodeVectorMath")
        back.operation = "SUBTRACT"
        back.inputs[1].default_value = uv_offset
        tree.links.new(traced, back.inputs[0])
        traced = back.outputs[0]
    tree.links.new(traced, emission.inputs["Color"])
    render.aov_output(tree, traced, "uv")
    for output, kind in (("Height", "h"), ("Shadow", "sh"), ("Alpha", "al"), ("Depth", "d")):
        render.aov_output(tree, node.outputs[output], kind)
    _frame_aovs(tree, uv_map if uv_map in ("UVMap", "Detail", "") else "UVMap")
    return material


def _frame_aovs(tree, uv_map="UVMap"):
    """Blender's own shading frame (5.x Cycles packs normals to ~1.5e-5) for the reference."""
    tangent = tree.nodes.new("ShaderNodeTangent")
    tangent.direction_type, tangent.uv_map = "UV_MAP", uv_map
    render.aov_output(tree, tangent.outputs["Tangent"], "frame_t")
    render.aov_output(tree, tree.nodes.new("ShaderNodeNewGeometry").outputs["Normal"], "frame_n")


AOVS = {"uv": "COLOR", "h": "VALUE", "sh": "VALUE", "al": "VALUE", "d": "VALUE", "frame_t": "COLOR", "frame_n": "COLOR"}


def _rays_for(plane, camera, result, resolution, *, mirror_u=False, size=(SIZE, SIZE)):
    """(pixel mask, surface uv (n, 2), tangent-space view (n, 3)) in Blender's shading frame;
    ``size``: the plane's mesh size (width, height)."""
    origins, direction, back = ortho_rays(camera, *resolution)
    uv, covered, clear = plane_hits(origins, direction, plane, size, mirror_u=mirror_u)
    mask = covered & clear
    return mask, uv[mask], _tangent_view(result, mask, back, mirror_u=mirror_u)


def _tangent_view(result, mask, back, *, mirror_u=False):
    """The unit vector ``back`` towards the eye in Blender's shading frame at the pixels ``mask`` (n, 3)."""
    n = result.aovs["frame_n"][mask].astype(np.float64)
    t = result.aovs["frame_t"][mask].astype(np.float64)
    b = np.cross(n, t) * (-1.0 if mirror_u else 1.0)  # a mirrored U: the bitangent keeps +V
    view = np.stack([(t * back).sum(-1), (b * back).sum(-1), (n * back).sum(-1)], -1)
    return view / np.linalg.norm(view, axis=-1, keepdims=True)


def _near_ties(trace, uv0, view, key="uv", tol=5e-5):
    base = getattr(trace(uv0, view), key)
    unstable = np.zeros(len(uv0), bool)
    for du, dz in ((2e-6, 1e-5), (-2e-6, -1e-5), (2e-6, -1e-5), (-2e-6, 1e-5)):
        tilted = view + np.array([dz, -dz, 0.0])
        other = getattr(trace(uv0 + du, tilted / np.linalg.norm(tilted, axis=-1, keepdims=True)), key)
        diff = np.abs(other - base)
        unstable |= (diff.max(-1) if diff.ndim == 2 else diff) > tol
    return unstable


def _assert_uv_close(name, actual, expected, ties, tol=1e-4, share=0.005):
    diff = np.abs(actual - expected).max(-1)
    bad = ~(diff <= tol)
    assert not (bad & ~ties).any(), f"{name}: {(bad & ~ties).sum()} pixels off by up to {diff[bad & ~ties].max():.3g}"
    assert bad.sum() <= max(1, share * len(diff)), f"{name}: {bad.sum()} near-tie pixels of {len(diff)}"
    return float(np.where(bad, 0, diff).max())


def _png16(name, pixels, folder):
    """A 16-bit PNG of ``pixels`` saved by Blender and loaded back; (image, what the shader reads)."""
    source, _ = _image(name + " source", pixels, float_buffer=True)
    scene = bpy.context.scene
    settings = scene.render.image_settings
    from bumpkit.addon import compat

    compat.set_single_image(settings, "PNG")
    settings.color_mode, settings.color_depth = "RGB", "16"
    path = folder / f"{name}.png"
    source.save_render(str(path), scene=scene)
    image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = "Non-Color"
    rows, cols = pixels.shape
    stored = np.zeros(rows * cols * 4, np.float32)
    image.pixels.foreach_get(stored)
    assert image.is_float and image.depth in (48, 64, 96, 128)  # 16 bits per channel load as float
    return image, stored.reshape(rows, cols, 4)[::-1, :, 0].copy()


def test_image_height_sources_linear_and_closest_non_square_8_16_32_bit(tmp_path):
    """Cycles reads the image like ``core.pom.bilinear_sampler`` / ``closest_sampler``."""
    rng = np.random.default_rng(7)
    rows, cols = 24, 40  # non-square
    coarse = rng.random((4, 6)).astype(np.float32)
    smooth = np.kron(coarse, np.ones((6, 7), np.float32))[:rows, :cols]
    smooth = (smooth + 0.25 * rng.random((rows, cols))).astype(np.float32) / 1.25
    cases = {}
    kinds = (("float-linear", True, "Linear"), ("byte-closest", False, "Closest"), ("byte-linear", False, "Linear"),
             ("png16-linear", "png16", "Linear"))
    planes = plane_grid([kind for kind, _, _ in kinds], size=SIZE, spacing=2.0, view_deg=50.0, azimuth_deg=250.0)
    for plane, (kind, float_buffer, interpolation) in zip(planes, kinds):
        if float_buffer == "png16":
            image, stored = _png16(kind, smooth, tmp_path)
        else:
            image, stored = _image(kind, smooth, float_buffer=float_buffer)
        group = builder.ensure(image, name=f"POM {kind}", max_steps=16, refinement="secant", refine_steps=2,
                                         interpolation=interpolation)
        plane.data.materials.append(_pom_material(kind, group, {"Min Steps": 8}))
        sampler = (core.bilinear_sampler if interpolation == "Linear" else core.closest_sampler)(stored)
        cases[kind] = (plane, sampler)
    resolution = (128, 32)
    camera = bpy.context.scene.camera
    result = render.render(aovs=AOVS, resolution=resolution)
    for kind, (plane, sampler) in cases.items():
        mask, uv0, view = _rays_for(plane, camera, result, resolution)

        def trace(u, v):
            return core.trace(sampler, u, v, min_steps=8, max_steps=16, refinement="secant", refine_steps=2)

        expected = trace(uv0, view)
        assert np.abs(expected.uv - uv0).max() > 0.02  # the relief does shift the UVs
        _assert_uv_close(kind, result.aovs["uv"][mask][:, :2], expected.uv, _near_ties(trace, uv0, view))


def test_osl_reads_a_height_image_by_path(tmp_path):
    """OSL image path: non-square EXR, bilinear and closest, tiling, with distinct texels right
    at the tile border: the rays read across it, so a lookup that blends the border texels
    with black (or wraps the wrong way) shows."""
    from bumpkit.addon.exr import write_exr

    rng = np.random.default_rng(11)
    pixels = (0.3 + 0.7 * np.kron(rng.random((3, 4)), np.ones((10, 11)))).astype(np.float32)  # 30 × 44
    pixels[0, :] = 0.95  # bright top and left rows meet the dark bottom and right ones across the seams
    pixels[-1, :] = 0.35
    pixels[:, 0] = 0.9
    pixels[:, -1] = 0.3
    path = tmp_path / "height.exr"
    write_exr(path, {"Y": pixels})
    image = bpy.data.images.load(str(path))
    assert tuple(image.size) == (44, 30)
    cases = {"linear": core.bilinear_sampler(pixels), "closest": core.closest_sampler(pixels)}
    planes = dict(zip(cases, plane_grid([f"osl image {interpolation}" for interpolation in cases], size=SIZE,
                                        spacing=2.0, view_deg=60.0, azimuth_deg=160.0)))
    for interpolation in cases:
        material, tree, emission = render.emission_material(f"osl image {interpolation}")
        script = builder.osl_script_node(tree, image=image, name=f"POM {interpolation}")
        uvmap = tree.nodes.new("ShaderNodeUVMap")
        tree.links.new(uvmap.outputs["UV"], script.inputs["UV"])
        options = {"Interpolation": interpolation, "Depth": 0.08, "MinSteps": 8, "MaxSteps": 24,
                   "Refinement": 3, "RefineSteps": 2, "NormalScheme": "none"}
        for key, value in options.items():
            script.inputs[key].default_value = value
        tree.links.new(script.outputs["TracedUV"], emission.inputs["Color"])
        _frame_aovs(tree)
        planes[interpolation].data.materials.append(material)
    resolution = (80, 40)
    camera = bpy.context.scene.camera
    frame = render.render(aovs=AOVS, resolution=resolution)
    traced = render.render(osl=True, resolution=resolution)
    for interpolation, sampler in cases.items():
        mask, uv0, view = _rays_for(planes[interpolation], camera, frame, resolution)

        def trace(u, v):
            return core.trace(sampler, u, v, depth=0.08, min_steps=8, max_steps=24, refinement="secant",
                              refine_steps=2)

        expected = trace(uv0, view)
        across = (expected.uv < 0).any(-1) | (expected.uv > 1).any(-1)
        assert across.sum() > 20  # rays that read across the tile border, where the border texels count
        _assert_uv_close(f"osl image {interpolation}", traced.rgb[mask][:, :2], expected.uv,
                         _near_ties(trace, uv0, view))
        if interpolation == "linear":  # a lookup that blends black in at the border would be told apart
            rows, cols = pixels.shape
            framed = core.bilinear_sampler(np.pad(pixels, 1), wrap=False)

            def black_border(q):
                q = q - np.floor(q)
                return framed(((q * (cols, rows) + 1) / (cols + 2, rows + 2)).astype(np.float32))

            blackened = core.trace(black_border, uv0, view, depth=0.08, min_steps=8, max_steps=24,
                                   refinement="secant", refine_steps=2)
            assert np.abs(blackened.uv - traced.rgb[mask][:, :2]).max() > 1e-3


def test_the_chosen_uv_map_and_its_tangent_sign_steer_the_ray():
    """A second, mirrored UV map "Detail": tracing along it must not follow the first map."""
    height = builder.demo_height_group()
    group = builder.ensure(height, name="POM detail", max_steps=16, refinement="pom", uv_map="Detail")
    plane = _plane("detail", 0.0, material=_pom_material("detail", group, {"Min Steps": 8}, uv_map="Detail"))
    layer = plane.data.uv_layers.new(name="Detail")
    uv = np.zeros(len(layer.data) * 2, np.float32)
    plane.data.uv_layers["UVMap"].data.foreach_get("uv", uv)
    uv[0::2] = 1.0 - uv[0::2]
    layer.data.foreach_set("uv", uv)
    resolution = (32, 32)
    camera = render.camera_ortho(scale=2.0, view_deg=55.0, azimuth_deg=200.0)
    result = render.render(aovs=AOVS, resolution=resolution)
    mask, uv0, view = _rays_for(plane, camera, result, resolution, mirror_u=True)

    def trace(u, v):
        return core.trace(core.demo_height, u, v, min_steps=8, max_steps=16)

    _assert_uv_close("detail", result.aovs["uv"][mask][:, :2], trace(uv0, view).uv, _near_ties(trace, uv0, view))
    unsigned = view * np.array([1.0, -1.0, 1.0])  # what an unsigned bitangent would trace
    assert np.abs(trace(uv0, unsigned).uv - result.aovs["uv"][mask][:, :2]).max() > 0.01


def test_an_empty_uv_map_name_follows_the_active_map_of_any_name():
    """uv_map="" on a mesh whose only UV map is "Paint" (mirrored in U): the tangent frame, its
    sign and the surface UV all come from it, in the node group and the OSL script."""
    built_maps = []
    height = builder.demo_height_group()
    group = builder.ensure(height, name="POM active", max_steps=16, refinement="pom", uv_map="")
    for node in group.nodes:  # Blender's nodes take "" as the default (active render) map
        if node.bl_idname in ("ShaderNodeTangent", "ShaderNodeNormalMap"):
            built_maps.append(node.uv_map)
    assert built_maps and set(built_maps) == {""}
    nodes, osl = plane_grid(["nodes", "osl"], size=SIZE, spacing=2.4, view_deg=55.0, azimuth_deg=200.0)
    nodes.data.materials.append(_pom_material("active", group, {"Min Steps": 8}, uv_map=""))
    material, tree, emission = render.emission_material("osl active")
    script = builder.osl_script_node(tree, "demo", name="POM active osl")
    uvmap = tree.nodes.new("ShaderNodeUVMap")
    assert uvmap.uv_map == ""
    tree.links.new(uvmap.outputs["UV"], script.inputs["UV"])
    for key, value in {"MinSteps": 8, "MaxSteps": 16, "Refinement": 1, "NormalScheme": "none"}.items():
        script.inputs[key].default_value = value
    tree.links.new(script.outputs["TracedUV"], emission.inputs["Color"])
    _frame_aovs(tree, "")
    osl.data.materials.append(material)
    for plane in (nodes, osl):
        layer = plane.data.uv_layers["UVMap"]
        layer.name = "Paint"
        uv = np.zeros(len(layer.data) * 2, np.float32)
        layer.data.foreach_get("uv", uv)
        uv[0::2] = 1.0 - uv[0::2]
        layer.data.foreach_set("uv", uv)
        assert [m.name for m in plane.data.uv_layers] == ["Paint"]
        assert builder.check_uv_map(plane, "") == ""
        with pytest.raises(ValueError, match=r"uv_map='UVMap': object '.*' has no such UV map \(it has 'Paint'\)"):
            builder.check_uv_map(plane, "UVMap")
    resolution = (64, 32)
    camera = bpy.context.scene.camera
    svm = render.render(aovs=AOVS, resolution=resolution)
    traced = render.render(osl=True, resolution=resolution)

    def trace(u, v):
        return core.trace(core.demo_height, u, v, min_steps=8, max_steps=16)

    for plane, image in ((nodes, svm.aovs["uv"]), (osl, traced.combined)):
        mask, uv0, view = _rays_for(plane, camera, svm, resolution, mirror_u=True)
        expected = trace(uv0, view)
        assert np.abs(expected.uv - uv0).max() > 0.02  # the relief does shift the UVs
        _assert_uv_close(f"{plane.name} active map", image[mask][:, :2], expected.uv, _near_ties(trace, uv0, view))


def _world(local, frame, mask):
    """Tangent-space vectors (N, 3) turned into unit world vectors by Blender's shading frame
    (the frame AOVs of ``frame`` at the pixels ``mask``; unsigned bitangent N × T)."""
    t, n = frame.aovs["frame_t"][mask].astype(np.float64), frame.aovs["frame_n"][mask].astype(np.float64)
    w = local[:, :1] * t + local[:, 1:2] * np.cross(n, t) + local[:, 2:] * n
    return w / np.linalg.norm(w, axis=-1, keepdims=True)


def _assert_normals_match(name, rendered, rendered_uv, frame, mask, hit_normal, tol_deg=0.05):
    """World normals ``rendered`` (N, 3) equal ``hit_normal(uv)`` (numpy, tangent space) at the
    shader's own hit UVs, except on near-tie pixels where the reference itself turns when the
    hit moves by ~1e-6 (at most 0.5 %); returns the reference (N, 3)."""
    from bumpkit.addon.core import normals as core_normals

    want = _world(hit_normal(rendered_uv).astype(np.float64), frame, mask)
    angle = core_normals.angle_deg(rendered, want)
    wobble = np.zeros(len(want))
    for du in ((2e-6, 0.0), (0.0, 2e-6), (-2e-6, -2e-6)):
        nudged = _world(hit_normal((rendered_uv + np.array(du, np.float32)).astype(np.float32)).astype(np.float64),
                        frame, mask)
        wobble = np.maximum(wobble, core_normals.angle_deg(nudged, want))
    off = ~(angle <= tol_deg)
    assert not (off & (wobble < 0.02)).any(), f"{name} normal: worst {angle[off & (wobble < 0.02)].max():.3g}°"
    assert off.sum() <= max(1, 0.005 * len(off)), f"{name} normal: {off.sum()} near-tie pixels"
    return want


def test_normals_of_a_non_square_height_image_match_numpy_in_nodes_and_osl(tmp_path):
    """A 64 × 32 height image: the normals' neighbours lie one texel apart along each axis
    (1/64, 1/32, :func:`builder.image_texel`), in the node group and the OSL script alike."""
    from bumpkit.addon.core import normals as core_normals
    from bumpkit.addon.exr import write_exr

    rng = np.random.default_rng(5)
    pixels = (0.2 + 0.6 * np.kron(rng.random((4, 8)), np.ones((8, 8)))
              + 0.2 * rng.random((32, 64))).astype(np.float32)
    path = tmp_path / "height.exr"
    write_exr(path, {"Y": pixels})
    image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = "Non-Color"
    texel = (1 / 64, 1 / 32)  # the reference's; the shaders get theirs from the image
    group = builder.ensure(image, name="POM image normals", max_steps=16, refinement="secant",
                                     refine_steps=2, normal_scheme=4)
    shader_texel = builder.image_texel(image)
    sockets = {"Min Steps": 8, "Texel U": shader_texel[0], "Texel V": shader_texel[1]}
    material = _pom_material("image normals", group, sockets)
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and n.node_tree == group)
    render.aov_output(material.node_tree, node.outputs["Normal"], "nrm")
    nodes, osl = plane_grid(["nodes", "osl"], size=SIZE, spacing=2.4, view_deg=40.0, azimuth_deg=230.0)
    nodes.data.materials.append(material)
    material, tree, emission = render.emission_material("osl image normals")
    script = builder.osl_script_node(tree, image=image, name="POM image normals")
    tree.links.new(tree.nodes.new("ShaderNodeUVMap").outputs["UV"], script.inputs["UV"])
    for key, value in {"MinSteps": 8, "MaxSteps": 16, "Refinement": 3, "RefineSteps": 2, "NormalScheme": "4"}.items():
        script.inputs[key].default_value = value
    tree.links.new(script.outputs["TracedUV"], emission.inputs["Color"])
    _frame_aovs(tree)
    osl.data.materials.append(material)
    resolution = (64, 32)
    camera = bpy.context.scene.camera
    svm = render.render(aovs=dict(AOVS, nrm="COLOR"), resolution=resolution)
    traced = render.render(osl=True, resolution=resolution)
    tree.links.new(script.outputs["Normal"], emission.inputs["Color"])
    osl_normal = render.render(osl=True, resolution=resolution)
    sampler = core.bilinear_sampler(pixels)
    for plane, image_uv, normal in ((nodes, svm.aovs["uv"], svm.aovs["nrm"]),
                                    (osl, traced.combined, osl_normal.combined)):
        mask, uv0, view = _rays_for(plane, camera, svm, resolution)
        rendered_uv = image_uv[mask][:, :2]
        want = _assert_normals_match(plane.name, normal[mask][:, :3], rendered_uv, svm, mask,
                                     lambda uv: core.hit_normal(sampler, uv, scheme=4, texel=texel))
        square = _world(core.hit_normal(sampler, rendered_uv, scheme=4), svm, mask)  # the old 1/256 both ways
        assert np.percentile(core_normals.angle_deg(square, want), 50) > 1.0


def test_scene_units_respect_object_scale_in_nodes_and_osl():
    """Depth in scene units: a plane scaled (1.5, 0.75, 1) and mirrored in nothing but scale.
    The traced UV and the Normal (whose V slope needs depth / lv, not depth / lu) match numpy."""
    from bumpkit.addon.core import normals as core_normals

    height = builder.demo_height_group()
    group = builder.ensure(height, name="POM scene", max_steps=16, refinement="pom", depth_units="SCENE",
                                     normal_scheme=4)
    sockets = {"Depth": 0.06, "Min Steps": 8, "Tile Size U": SIZE, "Tile Size V": SIZE}
    material = _pom_material("scene", group, sockets)
    render.aov_output(material.node_tree, next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"
                                               and n.node_tree == group).outputs["Normal"], "nrm")
    nodes, osl = plane_grid(["nodes", "osl"], size=SIZE, spacing=3.0, view_deg=60.0, azimuth_deg=300.0)
    nodes.data.materials.append(material)
    material, tree, emission = render.emission_material("osl")
    script = osl_support.script_node(tree, builder.osl_source("demo"), name="pom", text_name="pom demo")
    uvmap = tree.nodes.new("ShaderNodeUVMap")
    tree.links.new(uvmap.outputs["UV"], script.inputs["UV"])
    for key, value in {"Depth": 0.06, "SceneUnits": 1, "MinSteps": 8, "MaxSteps": 16, "Refinement": 1,
                       "NormalScheme": "4"}.items():
        script.inputs[key].default_value = value
    tree.links.new(script.outputs["TracedUV"], emission.inputs["Color"])
    _frame_aovs(tree)
    osl.data.materials.append(material)
    for plane in (nodes, osl):
        plane.scale = (1.5, 0.75, 1.0)
    resolution = (96, 32)
    camera = bpy.context.scene.camera
    svm = render.render(aovs=dict(AOVS, nrm="COLOR"), resolution=resolution)
    traced = render.render(osl=True, resolution=resolution)
    tree.links.new(script.outputs["Normal"], emission.inputs["Color"])  # OSL has no AOVs: a second render
    osl_normal = render.render(osl=True, resolution=resolution)
    tile = (SIZE * 1.5, SIZE * 0.75)  # scene length of one UV unit along U and V
    for plane, image, normal in ((nodes, svm.aovs["uv"], svm.aovs["nrm"]), (osl, traced.combined, osl_normal.combined)):
        mask, uv0, view = _rays_for(plane, camera, svm, resolution)

        def trace(u, v):
            return core.trace(core.demo_height, u, v, depth=0.06, tile=tile, min_steps=8, max_steps=16)

        expected = trace(uv0, view)
        unscaled = core.trace(core.demo_height, uv0, view, depth=0.06, tile=(SIZE, SIZE), min_steps=8, max_steps=16)
        assert np.abs(expected.uv - unscaled.uv).max() > 0.01  # the scale does matter
        rendered_uv = image[mask][:, :2]
        _assert_uv_close(plane.name, rendered_uv, expected.uv, _near_ties(trace, uv0, view))

        want = _assert_normals_match(plane.name, normal[mask][:, :3], rendered_uv, svm, mask,
                                     lambda uv: core.hit_normal(core.demo_height, uv, scheme=4, depth=0.06, tile=tile))
        one_length = _world(core_normals.normal_at(core.demo_height, rendered_uv, scheme=4, strength=0.06 / tile[0]),
                            svm, mask)
        assert core_normals.angle_deg(one_length, want).max() > 1.0  # ignoring the V stretch would show


def test_lod_fades_to_the_plain_uv_with_camera_depth():
    height = builder.demo_height_group()
    group = builder.ensure(height, name="POM lod", max_steps=16, lod=True)
    plane = _plane("lod", 0.0, material=_pom_material("lod", group, {"LOD Start": 9.5, "LOD Length": 1.0, "Min Steps": 8}))
    resolution = (32, 32)
    camera = render.camera_ortho(scale=2.0, view_deg=45.0, azimuth_deg=270.0, distance=10.0)
    result = render.render(aovs=AOVS, resolution=resolution)
    mask, uv0, view = _rays_for(plane, camera, result, resolution)
    origins, direction, back = ortho_rays(camera, *resolution)
    point = np.stack([(uv0[:, 0] - 0.5) * SIZE, (uv0[:, 1] - 0.5) * SIZE, np.zeros(len(uv0))], -1)
    zdepth = (np.array(camera.matrix_world.translation) - point) @ back
    fade = core.lod_fade(zdepth, 9.5, 1.0)
    assert fade.min() == 0 and fade.max() == 1  # near pixels trace, far ones are plain

    def trace(u, v):
        return core.trace(core.demo_height, u, v, min_steps=8, max_steps=16, fade=fade)

    _assert_uv_close("lod", result.aovs["uv"][mask][:, :2], trace(uv0, view).uv, _near_ties(trace, uv0, view))


STIFF_CAMERA_DEG = 30.0  # the stiff-case camera looks 30° off vertical, from -Y
STIFF_LIGHT = (0.3, -0.5, 0.4)  # world-space direction towards the light of the shadowed cases
Z_CLAMP_DEG = 89.97  # view z = cos 89.97° ≈ 5.2e-4 < core.Z_MIN: the clamp of the view z holds
Z_CLAMP_DEPTH = 0.002  # there: 2 UV units of parallax per unit of height (1/Z_MIN of the depth)
STRETCH = 0.01  # object scale along V of the stretched plane: its tangent plane is squeezed 100:1
STRETCH_MESH = (SIZE, 0.9 / STRETCH)  # a 1.8 × 90 mesh, 1.8 × 0.9 in the scene
STRETCH_TILE = (SIZE, 0.9)  # scene length of one UV unit along U and V on it
FLAT = ("depth 0", "constant 0", "constant 1")  # cases whose relief normal is the surface normal


def _turn_edge_on(plane, view_deg):
    """Turn ``plane`` about X so the stiff-case camera sees it ``view_deg`` from its normal (the
    camera leans towards -Y, the plane's normal towards +Y), stretched along V to stay visible."""
    plane.rotation_euler = (math.radians(STIFF_CAMERA_DEG - view_deg), 0.0, 0.0)
    plane.scale = (1.0, 0.5 / math.cos(math.radians(view_deg)), 1.0)


def _view_angle_deg(plane, camera):
    """Measured angle between the plane's world normal and the direction towards the camera."""
    bpy.context.view_layer.update()
    normal = (plane.matrix_world.to_3x3().inverted().transposed() @ Vector((0.0, 0.0, 1.0))).normalized()
    towards_eye = (camera.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))).normalized()
    return math.degrees(math.acos(max(-1.0, min(1.0, normal.dot(towards_eye)))))


def _stiff_planes(materials, extras):
    """The stiff cases' planes in rows of five under the stiff-case camera, each with its material
    (``materials``: {case: material}); a case's ``extra`` turns, stretches or strips its plane.
    Returns ({case: plane}, camera)."""
    planes = dict(zip(materials, plane_grid(materials, columns=5, size=SIZE, spacing=2.0, view_deg=STIFF_CAMERA_DEG,
                                            azimuth_deg=270.0, distance=2000.0)))
    for name, plane in planes.items():
        plane.data.materials.append(materials[name])
        extra = extras[name]
        if "view" in extra:
            _turn_edge_on(plane, extra["view"])
        if "stretch" in extra:
            plane.data.transform(Matrix.Diagonal((1.0, STRETCH_MESH[1] / SIZE, 1.0, 1.0)))  # the STRETCH_MESH
            plane.scale = (1.0, STRETCH, 1.0)
        if extra.get("no_uv"):
            plane.data.uv_layers.remove(plane.data.uv_layers[0])
    return planes, bpy.context.scene.camera


def _check_stiff_case(name, plane, extra, camera, frame, resolution, out, *, depth, trace, half_float=False):
    """One stiff case's pixels: finite; height, shadow and alpha in range; unit normals on the
    outer side of the surface (the surface normal itself where the relief is flat); traced UVs
    within this plane's own parallax reach; where the view reaches the z clamp and on the
    stretched plane, traced UVs (and there normals) equal to numpy's.

    ``out``: full images "uv" (minus the case's UV offset), "nrm", "h", "sh", "al";
    ``trace(uv, view, **options)``: the numpy tracer with this case's options; ``depth``: its
    Depth. ``half_float``: the render's passes hold half floats (EEVEE: 11 bits, so ~5e-4 of a
    value; the z-clamp case, whose traced UVs reach 2, is then held to its reach only).
    """
    from bumpkit.addon.core import normals as core_normals

    stretched = "stretch" in extra
    mask, uv0, view = _rays_for(plane, camera, frame, resolution, size=STRETCH_MESH if stretched else (SIZE, SIZE))
    assert mask.sum() >= 8, f"{name}: {mask.sum()} pixels"
    for key, image in out.items():
        assert np.isfinite(image[mask]).all(), f"{name}: non-finite {key}"
    uv, normal = out["uv"][mask][:, :2].astype(np.float64), out["nrm"][mask][:, :3]
    h, sh, al = out["h"][mask], out["sh"][mask], out["al"][mask]
    assert h.min() >= 0 and h.max() <= 1 and sh.min() >= 0 and sh.max() <= 1, name
    assert np.isin(al, (0.0, 1.0)).all(), name
    surface = frame.aovs["frame_n"][mask].astype(np.float64)
    surface /= np.linalg.norm(surface, axis=-1, keepdims=True)
    unit_tol, flat_tol_deg = (2e-3, 0.1) if half_float else (1e-3, 0.05)
    assert np.abs(np.linalg.norm(normal, axis=-1) - 1).max() < unit_tol, f"{name}: normals not unit"
    assert ((normal * surface).sum(-1) > 0).all(), f"{name}: normals turned inside the surface"
    if name in FLAT:
        assert core_normals.angle_deg(normal, surface).max() < flat_tol_deg, f"{name}: a flat relief's normal is tilted"
    if name == "constant 1":  # every ray starts on the surface (f = 0 at h = 1) and stays there
        assert (h == 1).all(), f"{name}: a ray starting on the surface moved to height {h.min():.3g}"
    if extra.get("no_uv"):
        return  # no surface UV to hold the traced one to
    tile = STRETCH_TILE if stretched else (1.0, 1.0)
    reach = np.abs(core.parallax(view, depth, tile)).astype(np.float64)  # from height 1 down to 0
    # float32 UVs near 1e5 lie 1/128 apart; rays from 2000 units away start ~1e-4 off
    slack = 2e-2 if "uv_offset" in extra else 5e-4 if "view" in extra else 1e-4
    if half_float:
        slack = np.maximum(slack, 1e-3 * np.maximum(1.0, np.abs(uv)))
    beyond = np.abs(uv - uv0) - (reach * 1.001 + slack)
    assert beyond.max() <= 0, f"{name}: traced UV {beyond.max():.3g} beyond its parallax reach"
    if "view" in extra:
        clamped = view[:, 2] < core.Z_MIN
        assert clamped.sum() >= 8, f"{name}: only {clamped.sum()} pixels see it beyond the z clamp"
        assert (al[clamped] == 0).any()  # clamped rays leave the tile
    else:
        assert (al == 1).any(), name
    if ("view" in extra and not half_float) or stretched:
        def traced(u, v):
            return trace(u, v, tile=tile)

        _assert_uv_close(name, uv, traced(uv0, view).uv, _near_ties(traced, uv0, view),
                         tol=1e-3 if half_float else 2e-4)
    if stretched:
        _assert_normals_match(name, normal, uv.astype(np.float32), frame, mask,
                              lambda q: core.hit_normal(core.demo_height, q, scheme=4, depth=depth, tile=tile),
                              tol_deg=0.5 if half_float else 0.05)  # half-float UVs: the reference is read ~1e-4 off


def test_stiff_cases_render_finite_and_bounded(engine):
    """The stiff cases in one render, each its own plane and material, each with the Normal
    output: checked by :func:`_check_stiff_case`; a mesh without UV map too."""
    spike_pixels = np.zeros((32, 32), np.float32)
    spike_pixels[10, 21] = 1.0
    spike, _ = _image("spike", spike_pixels, float_buffer=True)
    demo = builder.demo_height_group()

    def constant(value):
        def build(tree):
            from bumpkit.node_groups.graph import Graph, add_socket

            add_socket(tree, "UV", "INPUT", "NodeSocketVector")
            add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
            Graph(tree).output("Height", value)

        from bumpkit.node_groups.graph import ensure_group

        return ensure_group(f"constant {value}", {"value": value}, build)

    full = dict(max_steps=8, refinement="secant", refine_steps=2, shadow_steps=3, clamp_uv=True, normal_scheme=4)
    plain = dict(max_steps=8, refinement="pom", normal_scheme=4)
    cases = {
        "z clamp": (demo, full, {"Depth": Z_CLAMP_DEPTH}, dict(view=Z_CLAMP_DEG)),
        "depth 0": (demo, full, {"Depth": 0.0}, {}),
        "depth 10x": (demo, full, {"Depth": 0.5}, {}),
        "constant 0": (constant(0.0), full, {}, {}),
        "constant 1": (constant(1.0), full, {}, {}),
        "spike": (spike, dict(full, interpolation="Closest"), {}, {}),
        "1 step": (demo, dict(max_steps=1, refinement="binary", refine_steps=2, normal_scheme=4), {"Min Steps": 1}, {}),
        "uv 1e5": (demo, plain, {}, dict(uv_offset=(1e5, 1e5, 0.0))),
        "stretch V": (demo, dict(plain, depth_units="SCENE"), {"Tile Size U": STRETCH_MESH[0],
                                                              "Tile Size V": STRETCH_MESH[1]}, dict(stretch=True)),
        "no uv map": (demo, dict(plain, uv_map=""), {}, dict(no_uv=True)),
    }
    if engine == "eevee":  # each material costs a shader compile: the GPU-sensitive half only
        cases = {k: cases[k] for k in ("z clamp", "depth 10x", "constant 0", "uv 1e5", "stretch V", "no uv map")}
    materials = {}
    for name, (height, options, sockets, extra) in cases.items():
        group = builder.ensure(height, name=f"POM {name}", **options)
        sockets = dict(sockets)
        if options.get("shadow_steps"):
            sockets["Light Direction"] = STIFF_LIGHT
        uv_map = options.get("uv_map", "UVMap")
        material = _pom_material(name, group, sockets, uv_offset=extra.get("uv_offset"), uv_map=uv_map)
        node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and n.node_tree == group)
        render.aov_output(material.node_tree, node.outputs["Normal"], "nrm")
        materials[name] = material
    planes, camera = _stiff_planes(materials, {name: case[3] for name, case in cases.items()})
    assert _view_angle_deg(planes["z clamp"], camera) == pytest.approx(Z_CLAMP_DEG, abs=1e-3)
    resolution = (80, 32)
    result = render.render(aovs=dict(AOVS, nrm="COLOR"), engine=engine, resolution=resolution)
    out = {key: result.aovs[key] for key in ("uv", "nrm", "h", "sh", "al")}
    for name, (height, options, sockets, extra) in cases.items():
        trace_options = {k: options[k] for k in ("max_steps", "refinement", "refine_steps", "clamp_uv") if k in options}

        depth = sockets.get("Depth", 0.05)

        def trace(u, v, **more):
            return core.trace(core.demo_height, u, v, depth=depth, min_steps=8, **trace_options, **more)

        _check_stiff_case(name, planes[name], extra, camera, result, resolution, out, depth=depth, trace=trace,
                          half_float=engine == "eevee")


def test_osl_stiff_cases_render_finite_and_bounded():
    """The stiff cases for the OSL script, one render per output (OSL has no AOVs), checked
    like the node group's."""
    constant = "float bumpkit_height_function(point uv) {{ return {0}; }}"
    full = {"MaxSteps": 8, "Refinement": 3, "RefineSteps": 2, "ShadowSteps": 3, "ClampUV": 1,
            "LightDirection": STIFF_LIGHT}
    cases = {
        "z clamp": ("demo", dict(full, Depth=Z_CLAMP_DEPTH), dict(view=Z_CLAMP_DEG)),
        "depth 0": ("demo", dict(full, Depth=0.0), {}),
        "depth 10x": ("demo", dict(full, Depth=0.5), {}),
        "constant 0": (constant.format("0.0"), full, {}),
        "constant 1": (constant.format("1.0"), full, {}),
        "1 step": ("demo", {"MinSteps": 1, "MaxSteps": 1, "Refinement": 2, "RefineSteps": 2}, {}),
        "uv 1e5": ("demo", {"MaxSteps": 8}, dict(uv_offset=(1e5, 1e5, 0.0))),
        "stretch V": ("demo", {"MaxSteps": 8, "SceneUnits": 1}, dict(stretch=True)),
        "no uv map": ("demo", {"MaxSteps": 8}, dict(no_uv=True)),
    }
    scripts, materials = [], {}
    for name, (height, sockets, extra) in cases.items():
        material, tree, emission = render.emission_material(f"osl {name}")
        script = builder.osl_script_node(tree, height, name=f"POM {name}")
        uvmap = tree.nodes.new("ShaderNodeUVMap")
        uvmap.uv_map = "" if extra.get("no_uv") else "UVMap"
        uv = uvmap.outputs["UV"]
        if "uv_offset" in extra:
            add = tree.nodes.new("ShaderNodeVectorMath")
            add.inputs[1].default_value = extra["uv_offset"]
            tree.links.new(uv, add.inputs[0])
            uv = add.outputs[0]
        tree.links.new(uv, script.inputs["UV"])
        for key, value in sockets.items():
            script.inputs[key].default_value = value
        combine = tree.nodes.new("ShaderNodeCombineXYZ")
        for output, axis in (("Height", "X"), ("Shadow", "Y"), ("Alpha", "Z")):
            tree.links.new(script.outputs[output], combine.inputs[axis])
        traced = script.outputs["TracedUV"]
        if "uv_offset" in extra:  # compared near the tile, as the node group's
            back = tree.nodes.new("ShaderNodeVectorMath")
            back.operation = "SUBTRACT"
            back.inputs[1].default_value = extra["uv_offset"]
            tree.links.new(traced, back.inputs[0])
            traced = back.outputs[0]
        _frame_aovs(tree, "" if extra.get("no_uv") else "UVMap")
        scripts.append((tree, {"TracedUV": traced, "values": combine.outputs[0], "Normal": script.outputs["Normal"]},
                        emission))
        materials[name] = material
    planes, camera = _stiff_planes(materials, {name: case[2] for name, case in cases.items()})
    assert _view_angle_deg(planes["z clamp"], camera) == pytest.approx(Z_CLAMP_DEG, abs=1e-3)
    resolution = (80, 32)
    frame = render.render(aovs=AOVS, resolution=resolution)
    images = {}
    for output in ("TracedUV", "values", "Normal"):
        for tree, sources, emission in scripts:
            tree.links.new(sources[output], emission.inputs["Color"])
        images[output] = render.render(osl=True, resolution=resolution).rgb
    values = images["values"]
    out = {"uv": images["TracedUV"], "nrm": images["Normal"], "h": values[..., 0], "sh": values[..., 1],
           "al": values[..., 2]}
    for name, (height, sockets, extra) in cases.items():
        options = {"max_steps": sockets.get("MaxSteps", 32), "min_steps": sockets.get("MinSteps", 8),
                   "refinement": core.REFINEMENTS[sockets.get("Refinement", 1)],
                   "refine_steps": sockets.get("RefineSteps", 4), "clamp_uv": bool(sockets.get("ClampUV", 0))}

        depth = sockets.get("Depth", 0.05)

        def trace(u, v, **more):
            return core.trace(core.demo_height, u, v, depth=depth, **options, **more)

        _check_stiff_case(name, planes[name], extra, camera, frame, resolution, out, depth=depth, trace=trace)


SLAB_HALF = 0.9  # half the edge of the slab's mesh, a cube; the object squeezes it to 1.8 × 1.8 × 0.018
SLAB_SQUEEZE = 0.01
SLAB_FACES = {  # visible face: (axis of its normal, its coordinate, the axes of U and V), object space
    "top": (2, SLAB_HALF, 0, 1),
    "front": (1, -SLAB_HALF, 0, 2),
}


def _slab(material):
    """A thin object: a cube of edge 1.8 scaled (1, 1, 0.01), UVs 0..1 on every face (U along
    +X on top and front, V along +Y on top and +Z on the front)."""
    a = SLAB_HALF
    corners = np.array([[x, y, z] for z in (-a, a) for y in (-a, a) for x in (-a, a)])  # index = x + 2y + 4z
    faces = [[4, 5, 7, 6], [0, 1, 5, 4], [0, 2, 3, 1], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    slab = render.uv_mesh(corners, faces, np.stack([square] * 6), name="slab")
    slab.data.polygons.foreach_set("use_smooth", np.zeros(6, bool))  # flat faces, flat shading frames
    slab.scale = (1.0, 1.0, SLAB_SQUEEZE)
    slab.data.materials.append(material)
    return slab


def _slab_rays(slab, camera, result, resolution, edge=1e-4):
    """Per visible face of the slab: (pixel mask, surface uv (n, 2), tangent-space view (n, 3));
    pixels within ``edge`` scene units of a face border are left out."""
    origins, direction, back = ortho_rays(camera, *resolution)
    m = np.array(slab.matrix_world, np.float64)
    inverse = np.linalg.inv(m)
    o = origins @ inverse[:3, :3].T + inverse[:3, 3]
    d = inverse[:3, :3] @ direction
    scale = np.linalg.norm(m[:3, :3], axis=0)  # scene length of one object unit along X, Y, Z
    hits = {}
    for name, (axis, level, u_axis, v_axis) in SLAB_FACES.items():
        t = (level - o[..., axis]) / d[axis]
        point = o + t[..., None] * d
        inside_u, inside_v = (SLAB_HALF - np.abs(point[..., a]) for a in (u_axis, v_axis))
        covered = np.minimum(inside_u, inside_v) >= 0
        clear = np.minimum(inside_u * scale[u_axis], inside_v * scale[v_axis]) > edge
        uv = np.stack([point[..., u_axis], point[..., v_axis]], -1) / (2 * SLAB_HALF) + 0.5
        hits[name] = (t, covered, clear, uv)
    nearest = np.minimum(*(np.where(h[1], h[0], np.inf) for h in hits.values()))
    rays = {}
    for name, (t, covered, clear, uv) in hits.items():
        mask = covered & clear & (t == nearest)
        rays[name] = (mask, uv[mask], _tangent_view(result, mask, back))
    return rays


def test_a_thin_object_seen_edge_on_traces_and_shades_like_numpy():
    """A slab 0.018 thick, seen 10° above its plane: depth in scene units, so on its front face
    (squeezed 100:1 by the object's scale along V) one UV unit spans 0.018 along V and 1.8 along
    U; on its top, seen at 80°, 1.8 both ways. Traced UVs and normals equal numpy's on both
    faces, in the node group and the OSL script; the normals are unit and face outwards."""
    from bumpkit.addon.core import normals as core_normals

    edge = 2 * SLAB_HALF
    depth, tiles = 0.004, {"top": (edge, edge), "front": (edge, edge * SLAB_SQUEEZE)}
    group = builder.ensure(builder.demo_height_group(), name="POM slab", max_steps=16, refinement="secant",
                                     refine_steps=2, depth_units="SCENE", normal_scheme=4)
    sockets = {"Depth": depth, "Min Steps": 8, "Tile Size U": edge, "Tile Size V": edge}
    material = _pom_material("slab", group, sockets)
    node = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup" and n.node_tree == group)
    render.aov_output(material.node_tree, node.outputs["Normal"], "nrm")
    slab = _slab(material)
    camera = render.camera_ortho(scale=0.24, view_deg=80.0, azimuth_deg=270.0, target=(0.0, -SLAB_HALF, 0.0))
    resolution = (96, 48)
    svm = render.render(aovs=dict(AOVS, nrm="COLOR"), resolution=resolution)

    material, tree, emission = render.emission_material("osl slab")
    script = builder.osl_script_node(tree, "demo", name="POM slab")
    tree.links.new(tree.nodes.new("ShaderNodeUVMap").outputs["UV"], script.inputs["UV"])
    for key, value in {"Depth": depth, "SceneUnits": 1, "MinSteps": 8, "MaxSteps": 16, "Refinement": 3,
                       "RefineSteps": 2, "NormalScheme": "4"}.items():
        script.inputs[key].default_value = value
    tree.links.new(script.outputs["TracedUV"], emission.inputs["Color"])
    slab.data.materials[0] = material
    traced = render.render(osl=True, resolution=resolution)
    tree.links.new(script.outputs["Normal"], emission.inputs["Color"])
    osl_normal = render.render(osl=True, resolution=resolution)

    rays = _slab_rays(slab, camera, svm, resolution)
    for backend, uv_image, normal_image in (("nodes", svm.aovs["uv"], svm.aovs["nrm"]),
                                            ("osl", traced.combined, osl_normal.combined)):
        for face, (mask, uv0, view) in rays.items():
            name, tile = f"{backend} {face}", tiles[face]
            assert mask.sum() >= 200, f"{name}: {mask.sum()} pixels"

            def trace(u, v):
                return core.trace(core.demo_height, u, v, depth=depth, tile=tile, min_steps=8, max_steps=16,
                                  refinement="secant", refine_steps=2)

            expected = trace(uv0, view)
            rendered_uv = uv_image[mask][:, :2]
            _assert_uv_close(name, rendered_uv, expected.uv, _near_ties(trace, uv0, view))
            normal = normal_image[mask][:, :3]
            surface = svm.aovs["frame_n"][mask]
            assert np.abs(np.linalg.norm(normal, axis=-1) - 1).max() < 1e-3, name
            assert ((normal * surface).sum(-1) > 0).all(), f"{name}: normals turned inside the surface"
            _assert_normals_match(name, normal, rendered_uv, svm, mask,
                                  lambda q: core.hit_normal(core.demo_height, q, scheme=4, depth=depth, tile=tile))
        front = rays["front"][2]
        assert np.abs(core.parallax(front, depth, tiles["front"])[:, 1]).max() > 0.02  # the squeeze does matter
