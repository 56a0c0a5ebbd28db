# SPDX-License-Identifier: GPL-3.0-or-later
"""DSPatch variation of the brick (use case 1) and heightmaps made of patches (use case 2)."""

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.core import brick as core
from bumpkit.addon.core import patchmap
from bumpkit.addon.exr import write_exr
from bumpkit.node_groups.brick_wall import brick_wall_material
from bumpkit.node_groups.dspatch_variation import (brick_variation_height, image_variation_height,
                                                  patch_heightmap_group)
from bumpkit.node_groups.graph import called_groups
from imagetest import assert_image_close, nonfinite_pixels

LAYOUT = patchmap.make_layout(size=17, count=(3, 2), seed=5)
GRID = (LAYOUT.columns, LAYOUT.rows, LAYOUT.size)
BRICKS = dict(bricks_x=4, bricks_y=8, mortar=0.125, tilt=0.1, seed=2)


@pytest.fixture
def patch_image(tmp_path):
    heights = patchmap.bake(LAYOUT)
    path = tmp_path / "patches.exr"
    write_exr(path, {"Y": heights})
    image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = "Non-Color"
    return image, heights


def _render_height(group, resolution=64, extra=None):
    plane = render.uv_plane(2.0)
    _, tree, emission = render.emission_material(obj=plane)
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], node.inputs["UV"])
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(node.outputs["Height"], combine.inputs[0])
    if extra:
        tree.links.new(node.outputs[extra], combine.inputs[1])
    tree.links.new(combine.outputs[0], emission.inputs["Color"])
    render.camera_ortho(2.0)
    return render.render(resolution=(resolution, resolution)).combined


def test_patch_per_brick_matches_reference_and_leaves_the_mortar_flat(patch_image):
    image, heights = patch_image
    group = brick_variation_height(image, LAYOUT, intensity=0.08, patch_seed=3, **BRICKS)
    result = _render_height(group, extra="Patch")
    u, v = core.pixel_centre_uv(64, 64)
    field = core.brick_field(u, v, **BRICKS)
    expected, patch = core.vary_bricks(field, heights, *GRID, intensity=0.08, seed=3)
    # the image lookup is Cycles' bilinear filter (float32, its own rounding of the texel position):
    # agreement to 1e-4 of patch values of about ±2 (RMSE ~3e-6)
    assert_image_close(result[..., 1], patch, name="dspatch-brick-patch", max_error=1e-4)
    assert_image_close(result[..., 0], expected, name="dspatch-brick-height", max_error=1e-4)
    mortar = field["mask"] == 0
    assert np.array_equal(result[..., 0][mortar], field["height"][mortar])  # mortar flat by default
    assert np.abs(expected - field["height"])[~mortar].max() > 0.02  # bricks got rough
    # one patch per brick, different patches on different bricks
    k = core.patch_index(field["id"], 3, LAYOUT.count)
    for brick_id in np.unique(field["id"])[:8]:
        assert np.unique(k[field["id"] == brick_id]).size == 1
    assert np.unique(k).size == LAYOUT.count


def test_mortar_intensity_and_any_mask(patch_image):
    _, heights = patch_image
    u, v = core.pixel_centre_uv(32, 32)
    field = core.brick_field(u, v, **BRICKS)
    rough_mortar, _ = core.vary_bricks(field, heights, *GRID, intensity=0.0, mortar_intensity=0.1)
    assert np.array_equal(rough_mortar[field["mask"] == 1], field["height"][field["mask"] == 1])
    everywhere, patch = core.vary_bricks(field, heights, *GRID, intensity=0.1, mask=np.ones_like(u))
    np.testing.assert_allclose(everywhere, np.clip(field["height"] + 0.1 * patch, 0, 1), atol=1e-6)


def test_varied_height_is_clamped_to_the_tracer_range(patch_image):
    """Strong patches push brick tops above 1 and mortar below 0: both backends clamp to 0..1."""
    image, heights = patch_image
    group = brick_variation_height(image, LAYOUT, intensity=0.6, mortar_intensity=0.9, **BRICKS)
    result = _render_height(group, resolution=32)[..., 0]
    u, v = core.pixel_centre_uv(32, 32)
    field = core.brick_field(u, v, **BRICKS)
    expected, patch = core.vary_bricks(field, heights, *GRID, intensity=0.6, mortar_intensity=0.9)
    weight = np.where(field["mask"] == 1, 0.6, 0.9)
    raw = field["height"] + weight * patch
    assert (raw > 1).mean() > 0.05 and (raw < 0).mean() > 0.01  # the clamp is exercised on both ends
    assert expected.min() == 0.0 and expected.max() == 1.0
    np.testing.assert_allclose(expected, np.clip(raw, 0, 1), rtol=0, atol=1e-6)
    assert_image_close(result, expected, name="dspatch-clamped", max_error=1e-4)


def test_heightmap_of_patches_matches_reference_and_shows_no_seam(patch_image):
    image, heights = patch_image
    group = patch_heightmap_group(image, LAYOUT, cells=(3, 3), patch_seed=1, amplitude=0.3)
    result = _render_height(group)
    u, v = core.pixel_centre_uv(64, 64)
    expected = core.patch_heightmap(u, v, heights, *GRID, cells=(3, 3), seed=1, amplitude=0.3)
    assert_image_close(result[..., 0], expected, name="dspatch-heightmap", max_error=1e-4)
    # no seam: along a line crossing cell borders and the tile border, the height changes by no
    # more than the largest step inside the patches (fine sampling, dyadic positions)
    n = 3 * 512
    line = (np.arange(2 * n) / n - 0.5).astype(np.float32)  # u from -0.5 to 1.5
    for fixed in (0.3, 0.0):
        along_u = core.patch_heightmap(line, np.full_like(line, fixed), heights, *GRID, cells=(3, 3), seed=1)
        along_v = core.patch_heightmap(np.full_like(line, fixed), line, heights, *GRID, cells=(3, 3), seed=1)
        for profile in (along_u, along_v):
            steps = np.abs(np.diff(profile))
            assert steps.max() < 8 * np.median(steps) + 1e-3
    # tileable
    assert np.array_equal(core.patch_heightmap(u, v, heights, *GRID), core.patch_heightmap(u + 1, v - 1, heights, *GRID))


def test_image_heightmap_with_patches(patch_image):
    """The same variation on an image heightmap with an id image (here the brick, baked)."""
    image, heights = patch_image
    u, v = core.pixel_centre_uv(128, 128)
    field = core.brick_field(u, v, **BRICKS)
    folder = image.filepath.rsplit("/", 1)[0]
    write_exr(f"{folder}/h.exr", {"Y": field["height"]})
    write_exr(f"{folder}/id.exr", {"Y": field["id"]})
    write_exr(f"{folder}/mask.exr", {"Y": field["mask"]})
    loaded = []
    for name in ("h", "id", "mask"):
        img = bpy.data.images.load(f"{folder}/{name}.exr")
        img.colorspace_settings.name = "Non-Color"
        loaded.append(img)
    group = image_variation_height(loaded[0], image, LAYOUT, id_image=loaded[1], mask_image=loaded[2],
                                   repeat=(4, 8), intensity=0.1)
    result = _render_height(group, resolution=128)
    # texel centres = pixel centres: the images read back exactly; cells of the repeat grid
    # are the brick cells (4 × 8), so the local UV is the cell-local position
    x, y = u * 4, v * 8
    local = np.stack([x - np.floor(x), y - np.floor(y)], -1)
    expected, _ = core.vary_bricks({**field, "local_uv": local}, heights, *GRID, intensity=0.1)
    assert_image_close(result[..., 0], expected, name="dspatch-image", max_error=1e-4)
    assert nonfinite_pixels(result) == (0, 0)


def _wall_render(plane, **options):
    material = brick_wall_material(obj=plane, max_steps=8, aovs=True, **options, **BRICKS)
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    render.aov_output(tree, bsdf.inputs["Normal"].links[0].from_socket, "normal")
    return render.render(aovs={"brick_mask": "VALUE", "traced_uv": "COLOR", "normal": "COLOR"}, resolution=(32, 32))


@pytest.mark.parametrize("target", ["height", "normals"])
def test_brick_wall_with_dspatch(patch_image, target):
    """Figure 4.14 (patches traced) and 4.13 (plain brick traced, patches only in the normals):
    against the same wall without patches, "normals" leaves the traced UV unchanged and tilts
    the normals of the bricks but not of the mortar (mortar intensity 0); "height" moves the
    traced UV."""
    image, _ = patch_image
    plane = render.uv_plane(2.0)
    render.sun((0.3, -0.4, -1.0))
    render.camera_ortho(2.0, view_deg=50.0)
    plain = _wall_render(plane)
    result = _wall_render(plane, dspatch=dict(image=image, layout=LAYOUT, target=target, intensity=0.1))
    tracer = bpy.data.node_groups["Brick Wall Tracing"]
    sources = {group.name for group in called_groups(tracer)}
    assert sources == ({"Brick Wall DSPatch Height"} if target == "height" else {"Brick Wall Height"})
    covered = result.alpha > 0.5
    assert nonfinite_pixels(result.combined) == (0, 0) and covered.sum() > 400
    moved = np.abs(result.aovs["traced_uv"] - plain.aovs["traced_uv"])[..., :2].max(-1)[covered]
    if target == "height":
        assert (moved > 1e-3).mean() > 0.05
        return
    assert moved.max() == 0.0  # the same (plain) brick is traced
    def unit(n):
        n = n[covered][:, :3]
        return n / np.linalg.norm(n, axis=-1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip((unit(result.aovs["normal"]) * unit(plain.aovs["normal"])).sum(-1), -1, 1)))
    brick = result.aovs["brick_mask"][covered] == 1
    # mortar farther than 2 normal texels (1/1024 UV) from any brick: its neighbours see no patch
    uv = result.aovs["traced_uv"][covered][:, :2]
    near = np.zeros(len(uv), bool)
    for du in (-2, 0, 2):
        for dv in (-2, 0, 2):
            near |= core.brick_field(uv[:, 0] + du / 1024, uv[:, 1] + dv / 1024, **BRICKS)["mask"] == 1
    mortar = ~near
    assert brick.sum() > 200 and mortar.sum() > 30
    # measured: bricks median 4.0° (4.2) / 4.4° (5.3), 10 % below 0.5-0.7°; that mortar exactly 0°
    assert np.median(angle[brick]) > 2.0 and (angle[brick] > 0.25).mean() > 0.85
    assert angle[mortar].max() < 1e-3


def test_dspatch_refusals(patch_image):
    image, _ = patch_image
    with pytest.raises(ValueError, match="target='both'"):
        brick_wall_material(dspatch=dict(image=image, layout=LAYOUT, target="both"))
    source = patch_heightmap_group(image, LAYOUT)
    groups = set(bpy.data.node_groups.keys())
    with pytest.raises(ValueError, match=r"dspatch target='height' with height_source='Bumpkit Patch Heightmap'.*"
                                         r"allowed are target='normals' or no height_source"):
        brick_wall_material(height_source=source, dspatch=dict(image=image, layout=LAYOUT))
    assert set(bpy.data.node_groups.keys()) == groups and "Brick Wall" not in bpy.data.materials  # nothing built
    for repeat in ((0, 4), (4, -1), (float("nan"), 4), ("a", 4), (4,)):
        with pytest.raises(ValueError, match=r"repeat=.*allowed are two numbers .* each 1 to 10000"):
            image_variation_height(image, image, LAYOUT, repeat=repeat)
    assert set(bpy.data.node_groups.keys()) == groups
