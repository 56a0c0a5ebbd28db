# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar operator ``bumpkit.bake_patchmap`` and the "Bumpkit" N-panel, driven headless."""

import bpy
import numpy as np
import pytest

from bumpkit.addon.core import diamond_square as ds
from bumpkit.addon.exr import read_exr
from bumpkit.addon.ui import bake_patchmap, panel


# Only this feature's parts of the sidebar (the ui package registers other features' too).
PARTS = (bake_patchmap, panel)


def register():
    for part in PARTS:
        part.register()


def unregister():
    for part in reversed(PARTS):
        part.unregister()


@pytest.fixture
def registered():
    register()
    try:
        yield
    finally:
        unregister()


def image_values(image):
    width, height = image.size
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(height, width, 4)[::-1]  # Blender's rows start at the bottom


def test_operator_bakes_loads_one_float_non_color_image(registered, tmp_path, capfd):
    out = tmp_path / "dspatch.exr"
    before = set(bpy.data.images)
    result = bpy.ops.bumpkit.bake_patchmap(filepath=str(out), size="17", columns=3, rows=2, seed=5,
                                           roughness=0.5, border="zero")
    assert result == {"FINISHED"}
    new = set(bpy.data.images) - before
    assert len(new) == 1 and len(bpy.data.images) == len(before) + 1
    image = new.pop()
    assert image.is_float and image.colorspace_settings.name == "Non-Color"
    assert tuple(image.size) == (51, 34)
    heights = read_exr(out)[0]["Y"]
    expected = ds.diamond_square(17, np.random.default_rng(5), columns=3, rows=2, roughness=0.5)
    assert heights.tobytes() == expected.tobytes()
    assert np.array_equal(image_values(image)[..., 0], heights)
    progress = bake_patchmap.last_progress
    assert len(progress) >= 5 and progress == sorted(progress) and progress[-1] == 1.0
    assert "Baked 3×2 patches of 17×17" in capfd.readouterr().out  # the status-bar report

    # baking the same file again (Overwrite ticked) reloads its image instead of adding one
    result = bpy.ops.bumpkit.bake_patchmap(filepath=str(out), size="17", columns=3, rows=2, seed=6, roughness=0.5,
                                           overwrite=True)
    assert result == {"FINISHED"} and len(bpy.data.images) == len(before) + 1
    again = ds.diamond_square(17, np.random.default_rng(6), columns=3, rows=2, roughness=0.5)
    assert np.array_equal(image_values(image)[..., 0], again)


def test_operator_with_levels_amplitudes_normals_and_half(registered, tmp_path):
    out, normal_path = tmp_path / "p.exr", tmp_path / "n.exr"
    before = len(bpy.data.images)
    result = bpy.ops.bumpkit.bake_patchmap(filepath=str(out), size="9", columns=2, rows=1, seed=1,
                                           amplitudes="1, 0.5, 0.25", levels="5,9", normals_path=str(normal_path),
                                           border="wrap", half=True)
    assert result == {"FINISHED"} and len(bpy.data.images) == before + 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n.exr", "p.exr", "p_5.exr"]
    heights = read_exr(out)[0]["Y"]
    expected = ds.diamond_square(9, np.random.default_rng(1), columns=2, border="wrap", amplitudes=(1, 0.5, 0.25))
    assert heights.dtype == np.float16 and np.array_equal(heights, expected.astype(np.float16))


@pytest.mark.parametrize("options, message", [
    ({"amplitudes": "1,2"}, "--amplitudes='1,2': 2 values, but --size 17 has 4 levels"),
    ({"levels": "9,33"}, "33 is larger than --size 17"),
    ({"filepath": "//relative.exr"}, "needs a saved file"),
    ({"filepath": ""}, "choose the EXR file"),
    ({"amplitudes": "1e6,1,1,1", "half": True}, "failed: --half: the heights reach .* beyond 65504"),
])
def test_operator_reports_bad_input_and_leaves_nothing(registered, tmp_path, options, message):
    before = len(bpy.data.images)
    options = {"filepath": str(tmp_path / "x.exr"), "size": "17", **options}
    with pytest.raises(RuntimeError, match=message):  # an ERROR report raises in bpy.ops
        bpy.ops.bumpkit.bake_patchmap(**options)
    assert len(bpy.data.images) == before
    assert list(tmp_path.iterdir()) == []


def test_operator_refuses_existing_file_without_overwrite(registered, tmp_path):
    out = tmp_path / "keep.exr"
    out.write_bytes(b"good")
    for options in ({}, {"overwrite": False}):  # off by default, as in the command
        with pytest.raises(RuntimeError, match="the file exists; tick Overwrite to replace it") as error:
            bpy.ops.bumpkit.bake_patchmap(filepath=str(out), size="9", **options)
        assert "--overwrite" not in str(error.value)
        assert out.read_bytes() == b"good" and list(tmp_path.iterdir()) == [out]
    # the sidebar's settings start with Overwrite off too, and the button copies them
    assert bpy.context.scene.bumpkit_patchmap.overwrite is False
    assert bpy.ops.bumpkit.bake_patchmap(filepath=str(out), size="9", overwrite=True) == {"FINISHED"}
    assert out.read_bytes() != b"good"


def test_registration_adds_and_removes_everything():
    names = ("BUMPKIT_OT_bake_patchmap", "BUMPKIT_PT_sidebar_shader", "BUMPKIT_PT_sidebar_view3d",
             "BUMPKIT_PG_patchmap")
    register()
    try:
        classes = (*bake_patchmap.CLASSES, *panel.CLASSES)
        assert sorted(cls.__name__ for cls in classes) == sorted(names)
        assert all(cls.is_registered for cls in classes)
        shader, view3d = bpy.types.BUMPKIT_PT_sidebar_shader, bpy.types.BUMPKIT_PT_sidebar_view3d
        assert (shader.bl_space_type, view3d.bl_space_type) == ("NODE_EDITOR", "VIEW_3D")
        assert shader.bl_region_type == view3d.bl_region_type == "UI"
        assert shader.bl_category == view3d.bl_category == "Bumpkit"
        assert set(bpy.types.BUMPKIT_OT_bake_patchmap.bl_options) == {"UNDO"}  # undoable, no redo panel
        assert "bake_patchmap" in [box.key for box in panel.boxes()]
        settings = bpy.context.scene.bumpkit_patchmap
        assert settings.size == "33" and settings.roughness == pytest.approx(0.55) and settings.border == "zero"
        operator_properties = bpy.ops.bumpkit.bake_patchmap.get_rna_type().properties.keys()
        assert set(bake_patchmap.NAMES) <= set(operator_properties)  # the panel copies every setting
    finally:
        unregister()
    assert not any(cls.is_registered for cls in classes)
    assert not hasattr(bpy.types.Scene, "bumpkit_patchmap")
    assert "bake_patchmap" not in [box.key for box in panel.boxes()]
