# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit farm``: OpenJD job bundles written, validated and run with the local runner
(openjd-cli), a failing task that fails alone and completes on a rerun, a split patchmap bake
equal to the single-process bake (bands of patch rows, their tasks run in this process, and cells
of one patch, through openjd), the time limit of a task, and refused input."""

import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml

from bumpkit.addon.core import diamond_square as ds
from bumpkit.addon.core import normals
from bumpkit.addon.core import patchmap as pm
from bumpkit.addon.exr import read_exr, read_render_passes
from conftest import ROOT, bumpkit_cli

pytest.importorskip("openjd.cli", reason="openjd-cli runs the bundles (make setup installs it)")

COLOURS = {"red": (1.0, 0.0, 0.0), "green": (0.0, 1.0, 0.0), "blue": (0.0, 0.0, 1.0)}


def farm(*args):
    """Run ``bumpkit farm ARGS`` in this process; (status, stdout, stderr)."""
    run = bumpkit_cli("farm", *args)
    return run.returncode, run.stdout, run.stderr


def flat_scene(folder, name, colour=None, fails=None):
    """A scene script of one emissive plane filling the view in ``colour`` (or one that raises)."""
    body = (f"    raise RuntimeError({fails!r})" if fails else textwrap.dedent(f"""\
        from bumpkit import render
        plane = render.uv_plane(size=2.0)
        _, tree, emission = render.emission_material("flat", obj=plane)
        emission.inputs["Color"].default_value = ({', '.join(map(str, colour))}, 1.0)
        render.camera_ortho(scale=2.0)""").replace("\n", "\n    "))
    path = folder / f"{name}.py"
    path.write_text(f"def build(scene):\n    {body.strip()}\n\n\nif __name__ == '__main__':\n"
                    f"    from bumpkit import render\n    render.scene_main(build)\n")
    return path


def assert_flat_render(path, colour):
    combined = read_render_passes(path)["Combined"]
    assert combined.shape == (16, 16, 4)
    expected = np.broadcast_to(np.array([*colour, 1.0], np.float32), combined.shape)
    np.testing.assert_array_equal(combined, expected)


@pytest.mark.render  # the scenes render in openjd's task processes
@pytest.mark.slow
def test_three_scenes_render_end_to_end_through_openjd_with_a_blender_binary(tmp_path):
    """The job parameter Blender set at run time: each task renders with that binary.

    No Blender binary ships with the pip module, so ``tests/blender_cli.py`` stands in for one
    (it runs Blender's command line on the bpy module); it notes each call in calls.txt.
    """
    scenes = [flat_scene(tmp_path, name, colour) for name, colour in COLOURS.items()]
    blender = tmp_path / "blender"
    blender.write_text(f"#!/bin/sh\necho call >> {tmp_path / 'calls.txt'}\n"
                       f"exec {sys.executable} {ROOT / 'tests' / 'blender_cli.py'} \"$@\"\n")
    blender.chmod(0o755)
    bundle = tmp_path / "job"
    status, stdout, stderr = farm("render", *scenes, "--bundle", bundle, "--exact", "--samples", 1,
                                  "--resolution", "16x16")
    assert status == 0, stderr
    assert "Render (3 tasks), List (1 tasks)" in stdout
    status, stdout, stderr = farm("run-local", bundle, "--job-param", f"Blender={blender}")
    assert status == 0, stderr
    assert stdout.count(": done in") == 4
    assert len((tmp_path / "calls.txt").read_text().splitlines()) == 3
    template = (bundle / "template.yaml").read_text()
    assert str(tmp_path) not in template  # the bundle can move: paths are parameters or relative
    document = yaml.safe_load(template)
    assert document["specificationVersion"] == "jobtemplate-2023-09"
    assert [s["name"] for s in document["steps"]] == ["Render", "List"]
    assert subprocess.run([sys.executable, "-m", "openjd", "check", str(bundle / "template.yaml")],
                          capture_output=True).returncode == 0
    for name, colour in COLOURS.items():
        assert (bundle / "scenes" / f"{name}.py").is_file()
        assert_flat_render(bundle / "output" / f"{name}.exr", colour)
    assert (bundle / "output" / "outputs.txt").read_text().split() == ["red.exr", "green.exr", "blue.exr"]


@pytest.mark.render  # the scenes render in openjd's task processes
@pytest.mark.slow
def test_failing_scenes_fail_alone_and_a_rerun_of_them_completes_the_job(tmp_path):
    good = flat_scene(tmp_path, "good", COLOURS["green"])
    broken = flat_scene(tmp_path, "broken", fails="the broken scene")
    gone = flat_scene(tmp_path, "gone", COLOURS["blue"])
    bundle = tmp_path / "job"
    status, _, stderr = farm("render", good, broken, gone, "--bundle", bundle, "--exact", "--resolution", "16x16")
    assert status == 0, stderr
    (bundle / "scenes" / "gone.py").unlink()  # a file missing on the farm's storage
    status, stdout, stderr = farm("run-local", bundle)
    assert status == 1
    assert "Render Scene=good.py: done" in stdout
    lines = stderr.splitlines()
    assert any(line.startswith("Render Scene=broken.py: failed: error: broken.py: RuntimeError: the broken scene")
               for line in lines), stderr
    assert any(line.startswith("Render Scene=gone.py: failed: error: gone.py: no such scene file") for line in lines)
    assert "List: not run, step Render has failed tasks" in stderr
    log = (bundle / "logs" / "Render-Scene=broken.py.log").read_text()
    assert "error: broken.py: RuntimeError: the broken scene" in log
    done = bundle / "output" / "good.exr"
    assert_flat_render(done, COLOURS["green"])
    assert not (bundle / "output" / "broken.exr").exists()

    # Fixed on the storage; only the failed tasks run again, then the final step.
    (bundle / "scenes" / "broken.py").write_text(flat_scene(tmp_path, "fixed", COLOURS["red"]).read_text())
    (bundle / "scenes" / "gone.py").write_text(gone.read_text())
    before = done.stat().st_mtime_ns
    status, stdout, stderr = farm("run-local", bundle, "--retry-failed")
    assert status == 0, stderr
    assert "good.py" not in stdout and "Scene=broken.py: done" in stdout and "List (one task): done" in stdout
    assert done.stat().st_mtime_ns == before
    assert_flat_render(bundle / "output" / "broken.exr", COLOURS["red"])
    assert_flat_render(bundle / "output" / "gone.exr", COLOURS["blue"])


def test_patch_row_bands_equal_the_rows_of_the_whole_bake():
    for border in ("zero", "wrap"):
        whole = ds.diamond_square(9, np.random.default_rng(4), columns=3, rows=4, border=border)
        for first in range(4):
            for stop in range(first + 1, 5):
                band = ds.diamond_square(9, np.random.default_rng(4), columns=3, rows=4, border=border,
                                         patch_rows=(first, stop))
                assert band.tobytes() == whole[first * 9:stop * 9].tobytes(), (border, first, stop)
    with pytest.raises(ValueError, match=r"patch_rows=\(2, 2\): must be \(first, stop\) with 0 ≤ first < stop ≤ 4"):
        ds.diamond_square(9, np.random.default_rng(4), columns=3, rows=4, patch_rows=(2, 2))


def test_every_split_of_a_patchmap_equals_the_whole_bake():
    for border, count in (("zero", (3, 2)), ("wrap", (2, 3)), ("zero", (1, 1))):
        layout = pm.make_layout(size=17, count=count, seed=5, border=border)
        whole = pm.bake(layout)
        counts = pm.split_counts(layout)
        assert counts == ([1, 2, 4, 8, 16] if count == (3, 2) else [1, 2, 3] if border == "wrap" else [1, 2, 4, 8])
        for parts in counts:
            split = pm.split(layout, parts)
            assert [p.first for p in split[1:]] == [p.stop for p in split[:-1]]
            assert (split[0].first, split[-1].stop) == (0, layout.height)
            for part in split:
                assert pm.bake_part(layout, part).tobytes() == whole[part.first:part.stop].tobytes(), (border, part)
    assert pm.parts_for(pm.make_layout(size=8193), 2**24) == 8  # 8193² is just over 4 · 2^24 texels: 8 cells


def run_in_this_process(bundle):
    """Every task of ``bundle`` run here, step by step: its ``python -m bumpkit`` arguments with the
    job parameters' defaults (paths in the bundle) and the task's parameter put in, as ``openjd run``
    puts them in for a task's own process."""
    document = yaml.safe_load((bundle / "template.yaml").read_text())
    values = {f"Param.{p['name']}": str(bundle / p["default"]) if p["type"] == "PATH" else str(p["default"])
              for p in document["parameterDefinitions"]}
    for step in document["steps"]:
        (task,) = step.get("parameterSpace", {}).get("taskParameterDefinitions", [{"name": "-", "range": "0-0"}])
        first, last = map(int, task["range"].split("-"))
        for value in range(first, last + 1):
            filled = {**values, f"Task.Param.{task['name']}": str(value)}
            args = [re.sub(r"\{\{(\S+?)\}\}", lambda name: filled[name[1]], arg)
                    for arg in step["script"]["actions"]["onRun"]["args"]]
            assert args[:2] == ["-m", "bumpkit"]
            run = bumpkit_cli(*args[2:])
            assert run.returncode == 0, (step["name"], value, run.stderr)


# The cells' job runs through openjd, slow: an openjd process and a task process for each task;
# the patch rows' job runs the same task commands in this process.
@pytest.mark.parametrize("border, count, parts, runner", [
    pytest.param("wrap", "4x5", 3, "here", id="patch-rows"),
    pytest.param("zero", "1x1", 2, "openjd", id="cells-of-one-patch", marks=pytest.mark.slow)])
def test_split_patchmap_bake_equals_the_single_process_bake_bit_for_bit(tmp_path, border, count, parts, runner):
    options = ["--size", 17, "--count", count, "--seed", 11, "--roughness", 0.6, "--levels", "5,9",
               "--border", border]
    bundle = tmp_path / "job"
    run_local = ["--run-local"] if runner == "openjd" else []
    status, stdout, stderr = farm("bake-patchmap", *options, "--out", "map.exr", "--normals", "map_n.exr",
                                  "--parts", parts, "--bundle", bundle, *run_local)
    assert status == 0, stderr
    assert f"Bake ({parts} tasks), Merge (1 tasks)" in stdout
    if runner == "here":
        run_in_this_process(bundle)
    single = tmp_path / "single"
    single.mkdir()
    single_bake = bumpkit_cli("bake-patchmap", *options, "--out", single / "map.exr", "--normals", single / "map_n.exr")
    assert single_bake.returncode == 0, single_bake.stderr
    for name in ("map.exr", "map_5.exr", "map_9.exr", "map_n.exr"):
        merged, _ = read_exr(bundle / "output" / name)
        alone, _ = read_exr(single / name)
        assert list(merged) == list(alone)
        for channel in merged:
            assert merged[channel].tobytes() == alone[channel].tobytes(), (name, channel)
        assert (bundle / "output" / name).read_bytes() == (single / name).read_bytes()
    # A rerun of one part is idempotent: the same bytes, in place.
    part = bundle / "output" / "map.parts" / f"part-0001-of-{parts:04d}.exr"
    first = part.read_bytes()
    assert farm("exec", "--timeout", 60, "--", "farm", "patchmap-part", "--part", 1, "--parts", parts,
                "--parts-dir", part.parent, *options)[0] == 0
    assert part.read_bytes() == first


def test_a_task_over_its_time_limit_fails_with_one_line_and_leaves_no_file(tmp_path):
    out = tmp_path / "big.exr"
    result = subprocess.run(
        # a child process: the time limit ends it; the whole bake takes seconds (4097² texels), and
        # a bigger one would spend its time allocating memory
        [sys.executable, "-m", "bumpkit", "farm", "exec", "--timeout", "0.2", "--", "bake-patchmap",
         "--size", "1025", "--count", "4x4", "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 124
    assert result.stderr.strip().splitlines()[-1] == "bumpkit bake-patchmap: error: timed out after 0.2 s"
    assert list(tmp_path.iterdir()) == []


def test_bad_input_is_one_line_and_writes_nothing(tmp_path):
    scene = flat_scene(tmp_path, "red", COLOURS["red"])
    bundle = tmp_path / "job"
    status, _, stderr = farm("render", scene, tmp_path / "none.py", "--bundle", bundle)
    assert status == 2 and stderr.strip().endswith("no such file") and "SCENE=" in stderr
    (tmp_path / "output").mkdir()
    (tmp_path / "output" / "red.exr").write_bytes(b"the user's render")
    status, _, stderr = farm("render", scene, "--bundle", bundle, "--out-dir", tmp_path / "output")
    assert status == 2 and "red.exr exist(s); pass --overwrite" in stderr
    status, _, stderr = farm("bake-patchmap", "--size", 17, "--count", "2x2", "--parts", 3, "--out", "m.exr",
                             "--bundle", bundle)
    assert status == 2 and "--parts=3: allowed are 1, 2, 4, 8, 16\n" in stderr
    status, _, stderr = farm("bake-patchmap", "--size", 17, "--count", "2x2", "--border", "wrap", "--parts", 4,
                             "--out", "m.exr", "--bundle", bundle)
    assert status == 2 and "--parts=4: allowed are 1, 2 (a wrap-border bake splits by whole patch rows only)" in stderr
    status, _, stderr = farm("bake-patchmap", "--size", 18, "--out", "m.exr", "--bundle", bundle)
    assert status == 2 and "--size=18: must be 2^m + 1" in stderr
    assert not bundle.exists()
    assert (tmp_path / "output" / "red.exr").read_bytes() == b"the user's render"
    project = tmp_path / "project"  # a folder of the user's that already holds a file of that name
    (project / "scenes").mkdir(parents=True)
    (project / "scenes" / scene.name).write_text("# the user's own scene\n")
    status, _, stderr = farm("render", scene, "--bundle", project)
    assert status == 2 and f"scenes/{scene.name} exists with other content; pass --overwrite" in stderr
    assert (project / "scenes" / scene.name).read_text() == "# the user's own scene\n"
    assert not (project / "template.yaml").exists()


@pytest.mark.slow  # an openjd process and a task process for each of the job's tasks
def test_normal_maps_of_several_heights_bake_as_tasks_equal_to_bake_normals(tmp_path):
    from bumpkit.addon.exr import write_exr

    rng = np.random.default_rng(2)
    heights = {name: rng.random((12, 20), dtype=np.float32) for name in ("rock", "bark")}
    for name, height in heights.items():
        write_exr(tmp_path / f"{name}.exr", {"Y": height})
    bundle = tmp_path / "job"
    status, stdout, stderr = farm("bake-normals", tmp_path / "rock.exr", tmp_path / "bark.exr", "--scheme", 8,
                                  "--strength", 3, "--wrap", "--bundle", bundle, "--run-local")
    assert status == 0, stderr
    assert "Normals (2 tasks), List (1 tasks)" in stdout
    assert "Normals Height=bark.exr,Normals=bark_normals.exr: done" in stdout
    for name, height in heights.items():
        expected = normals.normal_map(height, scheme=8, strength=3.0, wrap=True)
        baked, _ = read_exr(bundle / "output" / f"{name}_normals.exr")
        assert list(baked) == ["RGB"] and baked["RGB"].tobytes() == expected.tobytes()
    assert (bundle / "output" / "outputs.txt").read_text().split() == ["rock_normals.exr", "bark_normals.exr"]
