# SPDX-License-Identifier: GPL-3.0-or-later
"""The command line and the bench frame."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bumpkit.addon import bench, cli

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "bumpkit", *args], capture_output=True, text=True, timeout=timeout)


def test_help_lists_the_subcommands():
    run = run_cli("--help")
    assert run.returncode == 0
    for command in ("render", "bench"):
        assert command in run.stdout


def test_bad_input_is_one_line_naming_the_parameter(tmp_path):
    run = run_cli("render", "scene.py", "--out", str(tmp_path / "x.exr"), "--resolution", "0x10")
    assert run.returncode == 2 and "--resolution" in run.stderr and "'0x10'" in run.stderr
    run = run_cli("render", "a.py", "b.py", "--out", str(tmp_path / "x.exr"))
    assert run.returncode == 2
    assert run.stderr.strip() == f"bumpkit render: error: --out={str(tmp_path / 'x.exr')!r}: one output file for 2 scenes; use --out-dir"
    run = run_cli("render", "a.py", "--out", str(tmp_path / "x.tif"))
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


def loaded_modules(*args, timeout=300):
    """(exit status, stderr without the import log, the modules imported) of ``python -X importtime -m bumpkit ARGS``."""
    run = subprocess.run([sys.executable, "-X", "importtime", "-m", "bumpkit", *map(str, args)],
                         capture_output=True, text=True, timeout=timeout)
    log = [line for line in run.stderr.splitlines() if line.startswith("import time:")]
    modules = {line.rsplit("|", 1)[-1].strip() for line in log}
    rest = "\n".join(line for line in run.stderr.splitlines() if not line.startswith("import time:"))
    return run.returncode, rest, modules


@pytest.mark.slow  # a child process per command
def test_help_and_numpy_bakes_do_not_load_blender(tmp_path):
    """bpy costs seconds and hundreds of MB: only the commands that need Blender load it."""
    status, _, modules = loaded_modules("--help")
    assert status == 0 and "bpy" not in modules
    status, stderr, modules = loaded_modules("bake-patchmap", "--size", 9, "--normals", tmp_path / "n.exr",
                                             "--out", tmp_path / "p.exr")
    assert status == 0, stderr
    assert "bpy" not in modules and "OpenEXR" in modules
    status, stderr, modules = loaded_modules("bake-normals", tmp_path / "p.exr", "--out", tmp_path / "normals.exr")
    assert status == 0 and "bpy" not in modules, stderr
    status, stderr, modules = loaded_modules("build-assets", "--out", tmp_path / "assets")  # this one needs it
    assert status == 0 and "bpy" in modules, stderr


def one_line_error(run):
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    return lines[0]


def test_option_values_with_a_leading_minus_and_a_missing_blender_are_one_line(tmp_path):
    run = run_cli("bake-patchmap", "--count", "-1x2", "--out", str(tmp_path / "x.exr"))
    assert run.returncode == 2
    assert one_line_error(run).startswith("bumpkit bake-patchmap: error: --count='-1x2': columns and rows")
    run = run_cli("bake-patchmap", "--size", "9", "--count")  # an argparse error is one line as well
    assert run.returncode == 2 and "--count: expected one argument" in one_line_error(run)
    scene = tmp_path / "scene.py"
    scene.write_text("pass\n")
    run = run_cli("render", str(scene), "--out", str(tmp_path / "x.exr"), "--blender", "/nonexistent/blender")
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
        run = run_cli(*commands_writing(out, height, scene)[command])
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
