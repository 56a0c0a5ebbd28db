# SPDX-License-Identifier: GPL-3.0-or-later
"""conftest's empty file: the quick reset gives what the factory reset gives, and a test that
changed the preferences brings the factory reset back before the next test."""

import bpy

from bumpkit import render
from conftest import full_reset, preferences_state, quick_reset, registered_addon, reset_for, rna_values

# the window manager, screens and workspaces are the interface; the paint tool settings crash
# the 4.2 module when read in an empty file; session_uid counts up with every data-block made
LEFT_OUT = frozenset({"session_uid", "tool_settings"})
INTERFACE = {"all_ids", "window_managers", "screens", "workspaces"}


def file_state():
    """Every data-block of the file with its properties, and the current scene."""
    blocks = {name: {block.name: rna_values(block, LEFT_OUT) for block in getattr(bpy.data, name)}
              for name in dir(bpy.data) if name not in INTERFACE
              and isinstance(getattr(bpy.data, name, None), bpy.types.bpy_prop_collection)}
    return blocks, bpy.context.scene.name


def test_the_quick_reset_gives_the_file_of_the_factory_reset():
    full_reset()
    factory = file_state()
    scene = bpy.context.scene
    plane = render.uv_plane()
    render.camera_ortho(scale=2.0)
    render.sun()
    render.emission_material(obj=plane)
    render.world_color((0.1, 0.2, 0.3))
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 7
    scene.frame_current = 12
    scene.view_settings.view_transform = "Standard"
    scene.render.resolution_x = 17
    bpy.data.scenes.new("Second")
    bpy.data.images.new("height", 4, 4, float_buffer=True)
    bpy.data.node_groups.new("group", "ShaderNodeTree")
    bpy.data.texts.new("notes")
    with registered_addon():
        bpy.data.materials.new("made while Bumpkit was enabled")
    assert file_state() != factory
    quick_reset()
    assert file_state() == factory


def test_a_changed_preference_brings_the_factory_reset_back(request):
    full_reset()
    factory = preferences_state()
    preferences = bpy.context.preferences
    for change in (lambda: setattr(preferences.edit, "undo_steps", 3),
                   lambda: preferences.filepaths.asset_libraries.new(name="Left", directory=bpy.app.tempdir)):
        change()
        assert preferences_state() != factory
        reset_for(request.node)  # what conftest does before the next test
        assert preferences_state() == factory
