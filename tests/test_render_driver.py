# SPDX-License-Identifier: GPL-3.0-or-later
"""The render driver: exact mode, AOVs, scene helpers, background processes and batches."""

import math
import subprocess
import sys
import textwrap
import time

import bpy
import numpy as np
import pytest
from mathutils import Vector

from bumpkit import render
from bumpkit.addon.bench.render_exact import _uv_plane_scene, u2_error
from bumpkit.addon.compat import new_material
from bumpkit.addon.exr import read_render_passes
from conftest import ROOT, bumpkit_cli
from imagetest import assert_image_close, nonfinite_pixels


def pixel_centre_uv(width, height):
    """The analytic UV of an orthographic plane filling the image, (H, W, 2), row 0 on top."""
    u = (np.arange(width) + 0.5) / width
    v = ((np.arange(height) + 0.5) / height)[::-1]
    return np.stack(np.broadcast_arrays(u[None, :], v[:, None]), -1)


def test_exact_mode_matches_pixel_centres(engine):
    _uv_plane_scene(48)
    result = render.render(aovs={"uv": "COLOR"}, engine=engine, resolution=(48, 32))
    # ortho scale spans the wider side: the 2-unit plane covers v = 1/6 .. 5/6 vertically
    expected = pixel_centre_uv(48, 32)
    expected[..., 1] = 0.5 + (expected[..., 1] - 0.5) * (32 / 48)
    # EEVEE keeps its render passes in half floats: exact there means within one half-float
    # ulp, which is 2^-11 for values in 0.5..1 (it was off by up to one ulp, never more)
    tolerance = 1e-6 if engine == "cycles" else 2.0**-11
    assert_image_close(result.aovs["uv"][..., :2], expected, name=f"exact-uv-{engine}", max_error=tolerance)
    assert_image_close(result.combined[..., :2], expected, name=f"exact-combined-{engine}", max_error=tolerance)
    assert result.combined.dtype == np.float32 and result.combined.shape == (32, 48, 4)
    assert result.alpha.min() == 1.0


@pytest.mark.parametrize("exact", [True, False])
def test_exact_mode_is_what_makes_nonlinear_values_exact(exact):
    """u² at the pixel centre: exact mode hits it; the default 1.5 px filter averages it away."""
    _uv_plane_scene(32)
    result = render.render(aovs={"u2": "VALUE"}, exact=exact, samples=None if exact else 16, resolution=(32, 32))
    if exact:
        assert u2_error(result.aovs["u2"]) < 1e-6
    else:
        assert u2_error(result.aovs["u2"]) > 1e-5


def test_value_aov_and_transparent_film():
    plane = render.uv_plane(size=1.0)  # covers the middle half of a 2-unit view
    _, tree, emission = render.emission_material(obj=plane)
    sep = tree.nodes.new("ShaderNodeSeparateXYZ")
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], sep.inputs[0])
    render.aov_output(tree, sep.outputs["X"], "u")
    render.camera_ortho(scale=2.0)
    result = render.render(aovs={"u": "VALUE"}, resolution=(16, 16))
    u = result.aovs["u"]
    assert u.shape == (16, 16)
    covered = result.alpha > 0.5
    assert covered.sum() == 64 and not covered[0].any()
    assert np.allclose(u[covered].reshape(8, 8)[0], (np.arange(8) + 0.5) / 8, atol=1e-6)


def test_perspective_camera_looks_at_target_from_view_angle():
    from bpy_extras.object_utils import world_to_camera_view

    scene = bpy.context.scene
    for view_deg, azimuth_deg in ((0, 0), (45, 30), (85, -120)):
        camera = render.camera_perspective(view_deg, azimuth_deg=azimuth_deg, distance=3.0, target=(0.5, -0.25, 0))
        bpy.context.view_layer.update()
        centre = world_to_camera_view(scene, camera, Vector((0.5, -0.25, 0)))
        assert centre.x == pytest.approx(0.5, abs=1e-6) and centre.y == pytest.approx(0.5, abs=1e-6)
        to_camera = (camera.matrix_world.translation - Vector((0.5, -0.25, 0))).normalized()
        assert math.degrees(to_camera.angle(Vector((0, 0, 1)))) == pytest.approx(view_deg, abs=1e-4)
        assert camera.matrix_world.to_3x3() @ Vector((0, 1, 0)) @ Vector((0, 0, 1)) >= -1e-9  # image up is up


def test_sun_direction():
    light = render.sun((1.0, 2.0, -2.0))
    bpy.context.view_layer.update()
    travel = light.matrix_world.to_3x3() @ Vector((0, 0, -1))
    assert (travel - Vector((1, 2, -2)).normalized()).length < 1e-6
    with pytest.raises(ValueError, match="direction"):
        render.sun((0, 0, 0))


def test_bad_render_arguments_name_the_parameter(tmp_path):
    _uv_plane_scene(8)
    with pytest.raises(ValueError, match=r"out=.*\.exr or \.png"):
        render.render_to_file(tmp_path / "x.jpg")
    with pytest.raises(ValueError, match="aov 'uv'"):
        render.render(aovs={"uv": "VECTOR"})
    with pytest.raises(ValueError, match="engine='LUXCORE'"):
        render.render(engine="LUXCORE")
    with pytest.raises(ValueError, match="view_deg=90"):
        render.camera_ortho(view_deg=90)


def _scene_script(folder, name, body):
    """Write a scene script whose build(scene) runs ``body``."""
    lines = ["def build(scene):", "    from bumpkit import render"]
    lines += ["    " + line for line in textwrap.dedent(body).strip().splitlines()]
    lines += ["", "", 'if __name__ == "__main__":', "    from bumpkit import render", "    render.scene_main(build)", ""]
    path = folder / name
    path.write_text("\n".join(lines))
    return path


UV_SCENE = """
plane = render.uv_plane(size=2.0)
_, tree, emission = render.emission_material(obj=plane)
uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
tree.links.new(uv, emission.inputs["Color"])
render.aov_output(tree, uv, "uv")
render.camera_ortho(scale=2.0)
"""


@pytest.mark.render
def test_cli_exact_render_matches_analytic_uv(tmp_path):
    """Acceptance: `python -m bumpkit render --exact` of an orthographic UV plane, to 1e-6."""
    scene = _scene_script(tmp_path, "uv.py", UV_SCENE)
    out = tmp_path / "uv.exr"
    run = subprocess.run([sys.executable, "-m", "bumpkit", "render", str(scene), "--out", str(out), "--exact",
                          "--resolution", "64x64", "--aov", "uv"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    passes = read_render_passes(out)
    assert_image_close(passes["uv"][..., :2], pixel_centre_uv(64, 64), name="cli-exact-uv", max_error=1e-6)
    assert nonfinite_pixels(passes["Combined"]) == (0, 0)


def test_batch_turns_failures_into_one_line_errors(tmp_path):
    good = _scene_script(tmp_path, "good.py", UV_SCENE)
    raises = _scene_script(tmp_path, "raises.py", 'raise ValueError("no bricks today")')
    hangs = _scene_script(tmp_path, "hangs.py", "import time\nwhile True: time.sleep(1)")
    crashes = _scene_script(tmp_path, "crashes.py", "import os, signal\nos.kill(os.getpid(), signal.SIGSEGV)")
    jobs = [render.Job(str(s), str(tmp_path / f"{s.stem}.exr"), {"exact": True, "resolution": (8, 8)})
            for s in (good, raises, hangs, crashes, tmp_path / "missing.py")]
    jobs.append(render.Job(str(good), str(tmp_path / "good-too.png"), {"resolution": (8, 8), "samples": 1}))
    start = time.perf_counter()
    results = render.render_batch(jobs, workers=2, timeout=20, progress=False)
    assert time.perf_counter() - start < 120
    errors = [r.error for r in results]
    assert errors[0] == "" and errors[5] == ""
    assert errors[1] == "raises.py: ValueError: no bricks today"
    assert errors[2] == "hangs.py: timed out after 20 s"
    assert errors[3] == "crashes.py: crashed (SIGSEGV)"
    assert errors[4].startswith("missing.py: no such scene file")
    assert all("\n" not in e for e in errors)
    assert (tmp_path / "good.exr").is_file() and (tmp_path / "good-too.png").is_file()
    assert not (tmp_path / "raises.exr").exists() and not (tmp_path / "hangs.exr").exists()


def test_cli_reports_failed_scene_and_exit_status(tmp_path):
    raises = _scene_script(tmp_path, "oops.py", 'raise RuntimeError("broken scene")')
    run = bumpkit_cli("render", raises, "--out", tmp_path / "o.exr")  # the scene runs in a child process
    assert run.returncode == 1
    assert "error: oops.py: RuntimeError: broken scene" in run.stderr


def test_scene_script_runs_under_a_blender_binary(tmp_path):
    """`--blender PATH` drives Blender's own command line: --python-expr, --python, then `--` args.

    No Blender binary ships with the pip module, so ``tests/blender_cli.py`` executes that
    command line on the bpy module, in Blender's order.
    """
    scene = _scene_script(tmp_path, "uv.py", UV_SCENE)
    blender = stand_in_blender(tmp_path)
    out = tmp_path / "uv.exr"
    render.render_file(scene, out, blender=blender, exact=True, resolution=(16, 16), aovs=["uv"], timeout=120)
    passes = read_render_passes(out)
    assert_image_close(passes["uv"][..., :2], pixel_centre_uv(16, 16), name="blender-binary-uv", max_error=1e-6)
    _uv_plane_scene(8)  # and a .blend file
    bpy.context.scene.render.resolution_x = bpy.context.scene.render.resolution_y = 8
    blend = tmp_path / "uv.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    render.render_file(blend, out, blender=blender, exact=True, aovs=["uv"], timeout=120)
    assert_image_close(read_render_passes(out)["uv"][..., :2], pixel_centre_uv(8, 8), name="blender-blend-uv",
                       max_error=1e-6)


def stand_in_blender(folder):
    """An executable that runs Blender's command line on the bpy module (``tests/blender_cli.py``)
    and leaves a mark in ``folder/blender-ran`` each time it runs."""
    blender = folder / "blender"
    blender.write_text(f"#!/bin/sh\necho ran >> '{folder / 'blender-ran'}'\n"
                       f"exec {sys.executable} {ROOT / 'tests' / 'blender_cli.py'} \"$@\"\n")
    blender.chmod(0o755)
    return blender


PLAIN_UV_SCRIPT = """
import bpy
for obj in list(bpy.data.objects):  # the start-up file's cube, light and camera
    bpy.data.objects.remove(obj)
bpy.ops.mesh.primitive_plane_add(size=2.0)
material = bpy.data.materials.new("UV")
if bpy.app.version < (5, 0, 0):
    material.use_nodes = True
nodes, links = material.node_tree.nodes, material.node_tree.links
nodes.clear()
emission = nodes.new("ShaderNodeEmission")
links.new(nodes.new("ShaderNodeTexCoord").outputs["UV"], emission.inputs["Color"])
links.new(emission.outputs[0], nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
bpy.context.active_object.data.materials.append(material)
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
camera.data.type = "ORTHO"
camera.data.ortho_scale = 2.0
camera.location = (0.0, 0.0, 5.0)
bpy.context.scene.collection.objects.link(camera)
bpy.context.scene.camera = camera
"""


@pytest.mark.parametrize("through", ["bpy module", "Blender binary"])
def test_a_plain_bpy_script_renders_the_scene_it_leaves(tmp_path, through):
    """No build(), no scene_main: the script builds a scene with bpy alone."""
    scene = tmp_path / "plain.py"
    scene.write_text(PLAIN_UV_SCRIPT)
    out = tmp_path / "plain.exr"
    blender = stand_in_blender(tmp_path) if through == "Blender binary" else None
    render.render_file(scene, out, blender=blender, exact=True, resolution=(16, 16), timeout=120)
    combined = read_render_passes(out)["Combined"]
    assert_image_close(combined[..., :2], pixel_centre_uv(16, 16), name=f"plain-script-{through}", max_error=1e-6)


def test_a_failed_render_keeps_the_last_good_image(tmp_path):
    scene = _scene_script(tmp_path, "uv.py", UV_SCENE)
    out = tmp_path / "uv.exr"
    render.render_file(scene, out, exact=True, resolution=(8, 8))
    good = out.read_bytes()
    scene.write_text(scene.read_text().replace("render.camera_ortho(scale=2.0)", 'raise RuntimeError("broken")'))
    with pytest.raises(render.RenderError, match="uv.py: RuntimeError: broken"):
        render.render_file(scene, out, exact=True, resolution=(8, 8))
    assert out.read_bytes() == good and sorted(p.name for p in tmp_path.iterdir()) == ["uv.exr", "uv.py"]


@pytest.mark.render
def test_blender_command_renders_with_the_running_blender(tmp_path):
    """``blender --command bumpkit render``: inside Blender, ``sys.executable`` is its bundled
    Python without bpy, so the workers must run ``bpy.app.binary_path``. The pip module leaves
    that path empty (its workers run this Python); here, in a process of its own (the path
    cannot be emptied again), it names a stand-in binary, through which the command handler
    runs as in Blender, up to the binary itself."""
    from bumpkit.addon.render.batch import blender_binary

    assert bpy.app.binary_path == "" and blender_binary() is None  # the pip module: this Python
    scene = _scene_script(tmp_path, "uv.py", UV_SCENE)
    out = tmp_path / "uv.exr"
    command = textwrap.dedent(f"""
        import bpy
        from bumpkit.addon import cli
        from bumpkit.addon.compat import exit_bpy_module
        bpy.app.binary_path = {str(stand_in_blender(tmp_path))!r}
        exit_bpy_module(cli.blender_command(["render", {str(scene)!r}, "--out", {str(out)!r}, "--exact",
                                             "--resolution", "8x8", "--aov", "uv"]))
        """)
    run = subprocess.run([sys.executable, "-c", command], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "blender-ran").read_text() == "ran\n"  # the worker was the binary
    assert_image_close(read_render_passes(out)["uv"][..., :2], pixel_centre_uv(8, 8), name="blender-command-uv",
                       max_error=1e-6)


def test_mirrored_uv_grid_and_uv_mesh():
    plane = render.uv_grid(2, 1, size=2.0, mirror_u=True)
    _, tree, emission = render.emission_material(obj=plane)
    tree.links.new(tree.nodes.new("ShaderNodeTexCoord").outputs["UV"], emission.inputs["Color"])
    render.camera_ortho(scale=2.0)
    result = render.render(resolution=(8, 8))
    u = 1.0 - (np.arange(8) + 0.5) / 8
    assert np.allclose(result.combined[..., 0], u[None, :], atol=1e-6)
    with pytest.raises(ValueError, match=r"faces \(1, 2\)"):
        render.uv_mesh([(0, 0, 0), (1, 0, 0)], [(0, 1)], [[(0, 0), (1, 0)]])


def test_world_helpers(tmp_path):
    from bumpkit.addon.exr import write_exr

    world = render.world_color((0.1, 0.2, 0.3), strength=2.0)
    background = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    assert tuple(background.inputs["Color"].default_value)[:3] == pytest.approx((0.1, 0.2, 0.3))
    path = tmp_path / "env.exr"
    write_exr(path, {c: np.full((4, 8), v, np.float32) for c, v in zip("RGB", (0.25, 0.5, 0.75))})
    world = render.world_environment(path, strength=0.5)
    texture = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert tuple(texture.image.size) == (8, 4) and len(bpy.data.worlds) == 1
    assert texture.outputs["Color"].links[0].to_node.bl_idname == "ShaderNodeBackground"


def test_blend_file_renders_without_unused_bumpkit_data(tmp_path):
    """`python -m bumpkit render scene.blend`: orphan Bumpkit data is left out of the render."""
    from bumpkit.node_groups.tags import tag
    from bumpkit.node_groups.graph import ensure_group

    _uv_plane_scene(16)
    bpy.context.scene.render.resolution_x = bpy.context.scene.render.resolution_y = 16
    # an OSL text no script node uses (texts are saved: Blender gives them a fake user), and a
    # Bumpkit group used only by a material nothing uses (kept alive by the material's fake user)
    tag(bpy.data.texts.new("unused.osl"), "osl")
    orphan = new_material("Unused")
    orphan.use_fake_user = True
    orphan.node_tree.nodes.new("ShaderNodeGroup").node_tree = ensure_group("Kept Group", {"n": 1}, lambda t: None)
    # a baked image the artist keeps with Fake User: the driver's copy leaves it out, the file keeps it
    tag(bpy.data.images.new("kept bake", 4, 4, float_buffer=True), "patchmap").use_fake_user = True
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    saved = blend.read_bytes()
    out = tmp_path / "scene.exr"
    result = render.render_file(blend, out, exact=True, aovs=["uv"], timeout=300)
    assert "left out unused {'node_groups': 0, 'texts': 1, 'images': 1}" in result.log
    assert blend.read_bytes() == saved
    assert_image_close(read_render_passes(out)["uv"][..., :2], pixel_centre_uv(16, 16), name="blend-uv", max_error=1e-6)
