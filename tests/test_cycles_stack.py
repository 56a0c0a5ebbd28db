# SPDX-License-Identifier: GPL-3.0-or-later
"""Cycles' shader stack (255 slots; a shader over it compiles empty and renders black, "out of SVM
stack space"): the brick wall's largest tracers that ``compat.cycles_stack_shadow_steps`` allows
on this Blender compile, the public builder refuses what would not, and a group saved with the
Separate XYZ reads of 5.2+ gets the dot products of a Blender before 5.2 on load."""

import json

import bpy
import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon import compat
from bumpkit.addon.core import brick as brick_core
from bumpkit.addon.generators.brick_wall import SIDEBAR_DEFAULTS
from bumpkit.node_groups.brick_wall import brick_wall_material, cycles_stack_refusal
from bumpkit.node_groups.graph import DOT_COMPONENTS

BEFORE_5_2 = bpy.app.version < (5, 2, 0)
OVERFLOW = "out of SVM stack space"  # Cycles logs it to stdout or stderr, by version
# the sidebar's brick: Cycles folds constants, so the measured cases used these values
BRICK = brick_core.keyword_values({p.name: SIDEBAR_DEFAULTS.get(p.name, p.default) for p in brick_core.PARAMS})


def _most_cells(camera_rays_only, shadow_steps=0):
    """The most cell steps of the exact tracer the rule allows with ``shadow_steps`` samples."""
    return max(n for n in range(1, 65)
               if compat.cycles_stack_shadow_steps("exact brick", n, shadow_steps, camera_rays_only) == shadow_steps)


def _largest_allowed():
    """The rule's largest cases on this Blender: build_brick_wall keywords by label. Where the rule
    allows every sample count (from 5.2; measured up to 64 at 256 steps), 8 samples: the heavy
    builds take minutes, and there the sample count bounds nothing."""
    cases = {}
    for camera in (False, True):
        cells = _most_cells(camera)
        cases[f"exact {cells} cells, camera {camera}"] = dict(tracing="exact", cell_steps=cells,
                                                              camera_rays_only=camera)
        for cells in (5, 23, _most_cells(camera, 1)):
            samples = compat.cycles_stack_shadow_steps("exact brick", cells, 64, camera)
            samples = 8 if samples == 64 else samples
            cases[f"exact {cells} cells {samples} samples, camera {camera}"] = dict(
                tracing="exact", cell_steps=cells, self_shadow=True, shadow_steps=samples, camera_rays_only=camera)
        samples = compat.cycles_stack_shadow_steps("brick steps", None, 64, camera)
        if samples < 64:
            cases[f"steps {samples} samples, camera {camera}"] = dict(self_shadow=True, shadow_steps=samples,
                                                                     camera_rays_only=camera)
    samples = compat.cycles_stack_shadow_steps("heightmap", None, 64)
    for search in ("linear", "cone") if samples < 64 else ():
        cases[f"baked {search} {samples} samples"] = dict(bake_size=512, search=search, self_shadow=True,
                                                          shadow_steps=samples)
    return cases


def test_the_largest_brick_walls_the_rule_allows_fit_cycles_stack(capfd):
    """Each on its own plane, one render: Cycles compiles every one (no "out of SVM stack
    space")."""
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    render.sun((0.3, -0.4, -1.0), strength=3.0)
    cases = _largest_allowed()
    for i, options in enumerate(cases.values()):
        plane = render.uv_plane(size=2.0)
        plane.location.x = 10.0 * i
        brick_wall_material(f"Largest {i}", obj=plane, depth=0.05, **options, **BRICK)
    capfd.readouterr()
    render.render(resolution=(4, 4), samples=1)
    printed = "".join(capfd.readouterr())
    over = [label for i, label in enumerate(cases) if f'"Largest {i}"' in printed]
    assert OVERFLOW not in printed, f"over Cycles' stack: {over}"


def test_the_public_builder_refuses_a_tracer_over_cycles_stack_and_builds_nothing():
    """One line naming the parameter and the allowed values, and no material, group or image
    left; the largest allowed one builds. From 5.2 only the exact tracer's cell steps are bounded."""
    reason = compat.CYCLES_STACK_REASON
    cells, camera_cells = _most_cells(False), _most_cells(True)
    refused = [
        (dict(tracing="exact", cell_steps=cells + 1),
         rf"cell_steps={cells + 1}: {reason} for more than {cells} cell steps of the exact tracer; "
         rf"allowed are 1 to {cells}, or tracing='steps'"),
        (dict(tracing="exact", cell_steps=camera_cells + 1, camera_rays_only=True),
         rf"cell_steps={camera_cells + 1}: {reason} for more than {camera_cells} cell steps of the exact "
         rf"tracer with camera_rays_only=True; allowed are 1 to {camera_cells}, or tracing='steps'"),
        (dict(tracing="exact", cell_steps=cells, self_shadow=True, shadow_steps=1),
         rf"shadow_steps=1: {reason} for self-shadow of the exact tracer with {cells} cell steps; "
         rf"allowed is self_shadow=False, or fewer cell_steps"),
    ]
    steps = compat.cycles_stack_shadow_steps("brick steps", None, 64)
    baked = compat.cycles_stack_shadow_steps("heightmap", None, 64)
    assert (steps < 64 and baked < 64) == BEFORE_5_2
    if BEFORE_5_2:
        refused += [
            (dict(self_shadow=True, shadow_steps=steps + 1),
             rf"shadow_steps={steps + 1}: {reason} for more self-shadow samples of the step tracer; "
             rf"allowed are 1 to {steps}, or self_shadow=False"),
            (dict(self_shadow=True, shadow_steps=baked + 1, bake_size=64),
             rf"shadow_steps={baked + 1}: {reason} for more self-shadow samples of the step tracer on a baked "
             rf"height; allowed are 1 to {baked}, or self_shadow=False"),
        ]
    for options, message in refused:
        before = (set(bpy.data.node_groups), set(bpy.data.images))
        with pytest.raises(ValueError, match=f"^{message}$"):
            brick_wall_material("Over", **options)
        assert "Over" not in bpy.data.materials and (set(bpy.data.node_groups), set(bpy.data.images)) == before
    assert brick_wall_material("Fits", tracing="exact", cell_steps=cells)["bumpkit_brick_wall"]


def _held_separate_xyz(tree):
    """Separate XYZ nodes with an output that nothing reads (what holds Cycles' stack before 5.2)."""
    return [n for n in tree.nodes if n.bl_idname == "ShaderNodeSeparateXYZ" and not all(s.is_linked for s in n.outputs)]


def _bumpkit_groups():
    return [g for g in bpy.data.node_groups if "bumpkit_options" in g]


# the step tracer at 64 steps with 16 samples: before 5.2 over 255 slots with Separate XYZ reads
HEAVY = dict(max_steps=64, self_shadow=True, shadow_steps=16, **BRICK)


def _heavy_wall_scene():
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    render.sun((0.3, -0.4, -1.0), strength=3.0)
    return brick_wall_material("Saved", obj=render.uv_plane(size=2.0), **HEAVY)


def test_a_group_saved_with_separate_xyz_reads_gets_dot_products_on_load_before_5_2(addon, tmp_path, monkeypatch,
                                                                                    capfd):
    """A file whose groups keep Separate XYZ (built as 5.2+ builds them) loaded where Cycles holds
    their unread outputs: the load turns them into this Blender's own groups (reused by the next
    build, so nothing else is rebuilt), and the wall renders (before 5.2 it rendered black)."""
    monkeypatch.setattr(compat, "separate_xyz_holds_unread_outputs", lambda: False)  # as 5.2+ builds
    _heavy_wall_scene()
    assert any(_held_separate_xyz(g) for g in _bumpkit_groups())
    capfd.readouterr()
    saved_image = render.render(resolution=(8, 8), samples=1).combined
    assert (OVERFLOW in "".join(capfd.readouterr())) == BEFORE_5_2  # the black a newer Blender's file gave here
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))

    monkeypatch.setattr(compat, "separate_xyz_holds_unread_outputs", lambda: True)  # as Blender before 5.2 loads
    bpy.ops.wm.open_mainfile(filepath=str(path))
    groups = _bumpkit_groups()
    assert groups and not any(_held_separate_xyz(g) for g in groups)
    assert all(json.loads(g["bumpkit_options"]).get(DOT_COMPONENTS[0]) == DOT_COMPONENTS[1] for g in groups)
    pointers = {g.name: g.as_pointer() for g in groups}
    brick_wall_material("Saved", **HEAVY)  # the same options: every group reused as loaded
    assert {g.name: g.as_pointer() for g in _bumpkit_groups()} == pointers
    capfd.readouterr()
    image = render.render(resolution=(8, 8), samples=1).combined
    assert OVERFLOW not in "".join(capfd.readouterr())
    assert image[..., :3].max() > 0.05
    if not BEFORE_5_2:  # the dot products read the same components: the same image
        assert np.array_equal(image, saved_image)
