# SPDX-License-Identifier: GPL-3.0-or-later
"""The command line and the bench frame."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bumpkit.addon import bench, cli
from conftest import bumpkit_cli

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def run_cli(*args, timeout=300):
    """``python -m bumpkit ARGS`` in a child process: the entry point itself (bumpkit_cli runs
    the same parser in this process, for the tests of what the commands say)."""
    return subprocess.run([sys.executable, "-m", "bumpkit", *args], capture_output=True, text=True, timeout=timeout)


def test_help_lists_the_subcommands():
    run = run_cli("--help")  # a child process: `python -m bumpkit` runs
    assert run.returncode == 0
    for command in ("render", "bench"):
        assert command in run.stdout


def test_bad_input_is_one_line_naming_the_parameter(tmp_path):
    run = bumpkit_cli("render", "scene.py", "--out", str(tmp_path / "x.exr"), "--resolution", "0x10")
    assert run.returncode == 2 and "--resolution" in run.stderr and "'0x10'" in run.stderr
    run = bumpkit_cli("render", "a.py", "b.py", "--out", str(tmp_path / "x.exr"))
    assert run.returncode == 2
    assert run.stderr.strip() == f"bumpkit render: error: --out={str(tmp_path / 'x.exr')!r}: one output file for 2 scenes; use --out-dir"
    run = bumpkit_cli("render", "a.py", "--out", str(tmp_path / "x.tif"))
    assert run.returncode == 2 and ".exr or .png" in run.stderr


def test_blender_command_handler_returns_exit_codes(capsys):
    """`blender --command bumpkit …` calls this handler (registered by the add-on)."""
    assert cli.blender_command(["--help"]) == 0
    assert "render" in capsys.readouterr().out
    assert cli.blender_command(["no-such-command"]) == 2


@pytest.mark.render
def test_bench_writes_report_and_plot(tmp_path):
    out = tmp_path / "render.json"
    run = run_cli("bench", "render", "--quick", "--out", str(out))
    assert run.returncode == 0, run.stderr
    report = json.loads(out.read_text())
    assert {"technique", "blender", "resolution", "quick", "rows"} <= set(report)
    assert report["technique"] == "render" and report["quick"] is True
    rows = {(r["backend"], r["variant"], r["params"]["resolution"]): r for r in report["rows"]}
    assert len(rows) == 4
    for (backend, variant, size), r in rows.items():
        assert backend == "blender" and r["seconds"] > 0 and r["metrics"]["nan_pixels"] == 0
        if variant == "exact":
            assert r["metrics"]["uv_error_max"] < 1e-6
        else:
            assert r["metrics"]["uv_error_max"] > 1e-6  # the filter blurs u²
    png = out.with_suffix(".png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000


def test_bench_rows_refuse_bad_values():
    with pytest.raises(ValueError, match="backend='gpu'"):
        bench.row("gpu", "x", {}, {}, 1.0)
    with pytest.raises(ValueError, match="metric err=nan"):
        bench.row("numpy", "x", {}, {"err": float("nan")}, 1.0)
    with pytest.raises(ValueError, match="technique='nope'"):
        bench.load("nope")


# The commands one after another in one child process, with the modules loaded after each.
COMMANDS_IN_A_CHILD = """
import json, sys
from bumpkit.addon import cli
report = []
for argv in json.loads(sys.argv[1]):
    try:
        status = cli.main(argv)
    except SystemExit as exit_:  # --help
        status = exit_.code
    report.append([status, sorted(sys.modules)])
import bpy  # the control: what a command that loads Blender would show
report.append([0, sorted(sys.modules)])
print("BUMPKIT-MODULES " + json.dumps(report))
from bumpkit.addon.compat import exit_bpy_module
exit_bpy_module(0)
"""


def loaded_modules(*commands, timeout=300):
    """[(exit status, the set of modules loaded by then)] after each of ``commands`` (argument
    lists), run in that order in one fresh process, then after an ``import bpy``; and its stderr."""
    run = subprocess.run([sys.executable, "-c", COMMANDS_IN_A_CHILD, json.dumps([list(map(str, c)) for c in commands])],
                         capture_output=True, text=True, timeout=timeout)
    lines = [line for line in run.stdout.splitlines() if line.startswith("BUMPKIT-MODULES ")]
    assert run.returncode == 0 and lines, run.stdout[-2000:] + run.stderr[-2000:]
    return [(status, set(modules)) for status, modules in json.loads(lines[-1].split(" ", 1)[1])], run.stderr


@pytest.mark.slow  # a child process that loads bpy at the end
def test_help_and_numpy_bakes_do_not_load_blender(tmp_path):
    """bpy costs seconds and hundreds of MB: only the commands that need Blender load it."""
    (help_, patchmap, normals, control), stderr = loaded_modules(
        ["--help"],
        ["bake-patchmap", "--size", 9, "--normals", tmp_path / "n.exr", "--out", tmp_path / "p.exr"],
        ["bake-normals", tmp_path / "p.exr", "--out", tmp_path / "normals.exr"])
    assert help_[0] == 0 and "bpy" not in help_[1]
    assert patchmap[0] == 0, stderr
    assert "bpy" not in patchmap[1] and "OpenEXR" in patchmap[1]
    assert normals[0] == 0 and "bpy" not in normals[1], stderr
    assert "bpy" in control[1]  # the report would show a loaded Blender (build-assets: test_assets.py)


def one_line_error(run):
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    return lines[0]


def test_option_values_with_a_leading_minus_and_a_missing_blender_are_one_line(tmp_path):
    run = bumpkit_cli("bake-patchmap", "--count", "-1x2", "--out", str(tmp_path / "x.exr"))
    assert run.returncode == 2
    assert one_line_error(run).startswith("bumpkit bake-patchmap: error: --count='-1x2': columns and rows")
    run = bumpkit_cli("bake-patchmap", "--size", "9", "--count")  # an argparse error is one line as well
    assert run.returncode == 2 and "--count: expected one argument" in one_line_error(run)
    scene = tmp_path / "scene.py"
    scene.write_text("pass\n")
    run = bumpkit_cli("render", str(scene), "--out", str(tmp_path / "x.exr"), "--blender", "/nonexistent/blender")
    assert run.returncode == 2
    assert one_line_error(run) == ("bumpkit render: error: --blender='/nonexistent/blender': no such file or "
                                   "command; give the path of a Blender binary")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.py"]


PLAIN_SCENE = """
import bpy
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
bpy.ops.mesh.primitive_plane_add(size=2.0)
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
camera.location = (0.0, 0.0, 4.0)
bpy.context.scene.collection.objects.link(camera)
bpy.context.scene.camera = camera
"""


def write_inputs(folder):
    """A height EXR and a plain scene script: the inputs of bake-normals and render."""
    import numpy as np

    from bumpkit.addon.exr import write_exr

    height = folder / "height.exr"
    write_exr(height, {"Y": np.random.default_rng(1).random((256, 256), np.float32)})
    scene = folder / "plain.py"
    scene.write_text(PLAIN_SCENE)
    return height, scene


def commands_writing(out, height, scene):
    return {"bake-patchmap": ["bake-patchmap", "--size", "257", "--out", str(out)],
            "bake-normals": ["bake-normals", str(height), "--out", str(out)],
            "render": ["render", str(scene), "--out", str(out), "--resolution", "256x256", "--samples", "1"]}


@pytest.mark.parametrize("command", ["bake-patchmap", "bake-normals", "render"])
def test_an_unwritable_folder_is_one_line_naming_it(tmp_path, command):
    """Root writes through chmod, so: /sys (the kernel's, refuses new files to root as well) and a
    folder path that runs through a regular file."""
    height, scene = write_inputs(tmp_path)
    (tmp_path / "a file").write_text("not a folder")
    for out, cause in ((Path("/sys/bumpkit.exr"), ("Permission denied", "Operation not permitted")),
                       (tmp_path / "a file" / "x.exr", ("is a file, not a folder",))):
        run = bumpkit_cli(*commands_writing(out, height, scene)[command])
        line = one_line_error(run)
        assert str(out.parent) in line and any(c in line for c in cause), line
        assert run.returncode == (1 if command == "render" else 2)  # the bakes refuse it before any work
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a file", "height.exr", "plain.py"]


def limit_file_size():
    """A file-size limit: writes past 64 KiB fail (EFBIG) as they would on a full disk (ENOSPC)."""
    import resource

    resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))


@pytest.mark.parametrize("command", ["bake-patchmap", "bake-normals",
                                     pytest.param("render", marks=pytest.mark.render)])
def test_a_full_disk_is_one_line_and_keeps_the_old_file(tmp_path, command):
    height, scene = write_inputs(tmp_path)
    out = tmp_path / "out.exr"
    out.write_bytes(b"the last good file")
    args = commands_writing(out, height, scene)[command] + (["--overwrite"] if command != "render" else [])
    run = subprocess.run([sys.executable, "-m", "bumpkit", *args], capture_output=True, text=True, timeout=300,
                         preexec_fn=limit_file_size)
    line = one_line_error(run)
    assert run.returncode == 1 and line.endswith(f"cannot write {out}: " + {
        "render": "the image writer stopped before the end of the file (is the disk full?)"}.get(
        command, "File too large")), line
    assert out.read_bytes() == b"the last good file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["height.exr", "out.exr", "plain.py"]
