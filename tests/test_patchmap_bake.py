# SPDX-License-Identifier: GPL-3.0-or-later
"""DSPatchmap bakes: EXR round trips and header, multi-level and normal-map files, the
``bake-patchmap`` command and its input checks, atomic writes, and Blender loading the EXR."""

import contextlib
import io
import os
import stat
import subprocess
from pathlib import Path

import bpy
import numpy as np
import pytest

from bumpkit.addon import cli, patchmap_command
from bumpkit.addon.pipelines import patchmap as patchmap_pipeline
from bumpkit.addon.core import diamond_square as ds
from bumpkit.addon.core import normals
from bumpkit.addon.core import patchmap as pm
from bumpkit.addon.exr import read_exr

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def bake_cli(*args):
    """Run ``bumpkit bake-patchmap`` in process; (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["bake-patchmap", *map(str, args)])
    return status, out.getvalue(), err.getvalue()


def reference(size, seed, columns, rows, border="zero", roughness=0.55):
    return ds.diamond_square(size, np.random.default_rng(seed), columns=columns, rows=rows, border=border,
                             roughness=roughness)


def files_in(folder):
    return sorted(p.name for p in Path(folder).iterdir())


def test_cli_bake_is_bit_exact_with_layout_header(tmp_path):
    out = tmp_path / "patches.exr"
    status, stdout, stderr = bake_cli("--size", 33, "--count", "8x8", "--seed", 7, "--roughness", 0.55,
                                      "--border", "zero", "--out", out)
    assert (status, stderr) == (0, "")
    assert "baked 8x8 patches of 33x33 (264x264 texels)" in stdout
    channels, header = read_exr(out)
    assert list(channels) == ["Y"] and channels["Y"].dtype == np.float32
    assert channels["Y"].tobytes() == reference(33, 7, 8, 8).tobytes()
    assert str(header["compression"]).endswith("ZIP_COMPRESSION")
    layout = pm.Layout.from_header(header)
    assert layout == pm.Layout(size=33, columns=8, rows=8, seed=7, border="zero",
                               amplitudes=tuple(0.55 ** l for l in range(5)), roughness=0.55, levels=())
    assert header["dspatch_numpy"] == np.__version__
    assert files_in(tmp_path) == ["patches.exr"]  # no temporary file left


def test_half_float_round_trip_within_half_precision(tmp_path):
    out = tmp_path / "half.exr"
    status, _, _ = bake_cli("--size", 65, "--count", "2x1", "--seed", 3, "--border", "wrap", "--half",
                            "--out", out)
    assert status == 0
    channels, header = read_exr(out)
    y = channels["Y"]
    assert y.dtype == np.float16
    exact = reference(65, 3, 2, 1, border="wrap")
    assert np.array_equal(y, exact.astype(np.float16))  # round to nearest half
    error = np.abs(y.astype(np.float32) - exact)
    assert np.all(error <= np.maximum(np.abs(exact) * 2.0**-11, 2.0**-25))
    assert pm.Layout.from_header(header).border == "wrap"


def test_explicit_amplitudes_and_levels_are_refinements(tmp_path):
    out = tmp_path / "p.exr"
    status, _, _ = bake_cli("--size", 33, "--count", "3x2", "--seed", 9, "--amplitudes", "1,0.6,0.3,0.2,0.1",
                            "--levels", "9,17,33", "--out", out)
    assert status == 0
    assert files_in(tmp_path) == ["p.exr", "p_17.exr", "p_9.exr"]
    amplitudes = (1, 0.6, 0.3, 0.2, 0.1)
    for n, path in ((33, out), (17, tmp_path / "p_17.exr"), (9, tmp_path / "p_9.exr")):
        channels, header = read_exr(path)
        alone = ds.diamond_square(n, np.random.default_rng(9), columns=3, rows=2,
                                  amplitudes=amplitudes[:n.bit_length() - 1])
        assert channels["Y"].tobytes() == alone.tobytes(), n  # each level equals its own bake
        layout = pm.Layout.from_header(header)
        assert (layout.size, layout.levels, layout.roughness) == (n, (9, 17, 33), None)
        assert layout.amplitudes == amplitudes[:n.bit_length() - 1]


def test_the_issue_example_command(tmp_path):
    status, stdout, stderr = bake_cli("--size", 33, "--count", "8x8", "--seed", 7, "--roughness", 0.55,
                                      "--border", "zero", "--out", tmp_path / "patches.exr",
                                      "--amplitudes", "1,0.5,0.25", "--levels", "9,17,33",
                                      "--normals", tmp_path / "normals.exr", "--half", "--overwrite")
    assert status == 0 and stderr == "bake-patchmap: note: --amplitudes replaces --roughness\n"
    assert files_in(tmp_path) == ["normals.exr", "patches.exr", "patches_17.exr", "patches_9.exr"]
    channels, header = read_exr(tmp_path / "patches.exr")
    layout = pm.Layout.from_header(header)
    assert layout.amplitudes == (1, 1, 1, 0.5, 0.25) and layout.levels == (9, 17, 33)
    expected = ds.diamond_square(33, np.random.default_rng(7), columns=8, rows=8, amplitudes=layout.amplitudes)
    assert np.array_equal(channels["Y"], expected.astype(np.float16))


def test_normal_map_per_patch(tmp_path):
    out, normal_path = tmp_path / "h.exr", tmp_path / "n.exr"
    status, _, _ = bake_cli("--size", 17, "--count", "3x2", "--seed", 4, "--normals", normal_path,
                            "--normal-strength", 4, "--out", out)
    assert status == 0
    heights = read_exr(out)[0]["Y"]
    channels, header = read_exr(normal_path)
    rgb = channels["RGB"] if "RGB" in channels else np.stack([channels[c] for c in "RGB"], -1)
    assert rgb.shape == (34, 51, 3) and np.isfinite(rgb).all()
    assert np.allclose(np.linalg.norm(rgb, axis=-1), 1, atol=1e-6)
    assert header["dspatch_normal_scheme"] == "4" and header["dspatch_normal_strength"] == "4.0"
    # zero border: each patch on its own, lying in a flat surface at height 0
    for k in range(6):
        patch = ds.patch(heights, 17, k, 3)
        alone = normals.normal_map(np.pad(patch, 1), scheme=4, strength=4.0)[1:-1, 1:-1]
        r, c = divmod(k, 3)
        assert np.array_equal(rgb[r * 17:(r + 1) * 17, c * 17:(c + 1) * 17], alone), k
    assert not np.allclose(rgb[..., 2], 1)  # not flat


def test_zero_normals_in_bands_equal_the_whole_map():
    layout = pm.make_layout(size=9, count="3x5", seed=6)
    heights = pm.bake(layout)
    whole = normals.normal_map(heights, scheme=4, strength=2.0)
    for band_texels in (1, 27 * 4, 27 * 7, 10**6):  # one row, 4 rows, 7 rows, everything
        assert np.array_equal(pm.patch_normals(heights, layout, strength=2.0, band_texels=band_texels), whole)


def test_wrap_normals_tile_each_patch():
    layout = pm.make_layout(size=17, count="2x2", seed=5, border="wrap")
    heights = pm.bake(layout)
    rgb = pm.patch_normals(heights, layout, strength=3.0)
    for k in range(4):
        patch = ds.patch(heights, 17, k, 2)
        r, c = divmod(k, 2)
        block = rgb[r * 17:(r + 1) * 17, c * 17:(c + 1) * 17]
        tiled = normals.normal_map(np.tile(patch[:-1, :-1], (3, 3)), scheme=4, strength=3.0)[16:33, 16:33]
        assert np.array_equal(block, tiled), k  # the normals of the seamless tiling, border included


@pytest.mark.parametrize("args, param, allowed", [
    (["--size", 30], "--size=30", "the nearest valid sizes are 17 or 33"),
    (["--size", 8195], "--size=8195", "nearest valid sizes are 8193"),
    (["--count", "0x4"], "--count='0x4'", "≥ 1"),
    (["--size", 8193, "--count", "3x3"], "--count=3x3", "pass --force"),
    (["--roughness", -0.5], "--roughness=-0.5", "finite number ≥ 0"),
    (["--roughness", "inf"], "--roughness=inf", "finite number ≥ 0"),
    (["--roughness", "abc"], "--roughness='abc'", "must be a number"),
    (["--roughness", "1e100"], "--roughness=1e+100", "the amplitudes reach 1e+400; allowed is at most 1e+12"),
    (["--normal-strength", "x"], "--normal-strength='x'", "must be a number"),
    (["--amplitudes", "1,nan,1,1,1"], "--amplitudes=", "finite number ≥ 0"),
    (["--amplitudes", "1,0.5,0.25"], "--amplitudes='1,0.5,0.25'", "give 5 (one per level)"),
    (["--border", "mirror"], "--border='mirror'", "allowed are zero, wrap"),
    (["--seed", "-3"], "--seed='-3'", "integer from 0"),
    (["--levels", "9,12"], "--levels='9,12'", "9 or 17"),
    (["--normal-strength", "1e9"], "--normal-strength=1000000000.0", "allowed is -1e+06 to 1e+06"),
])
def test_bad_input_one_line_status_2_nothing_written(tmp_path, args, param, allowed):
    status, stdout, stderr = bake_cli(*args, "--out", tmp_path / "x.exr", "--normals", tmp_path / "n.exr")
    assert status == 2 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bumpkit bake-patchmap: error: {param}"), stderr
    assert allowed in lines[0]
    assert files_in(tmp_path) == []


def test_missing_out_and_missing_folder(tmp_path):
    status, _, stderr = bake_cli("--size", 9)
    assert status == 2 and "--out: required" in stderr
    status, _, stderr = bake_cli("--size", 9, "--out", tmp_path / "nope" / "x.exr")
    assert status == 2 and "does not exist" in stderr and len(stderr.splitlines()) == 1


@contextlib.contextmanager
def read_only(folder):
    """Make ``folder`` read-only, for root too (chmod, and the immutable flag if needed)."""
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    immutable = False
    try:
        if os.access(folder, os.W_OK):  # root ignores the mode bits
            subprocess.run(["chattr", "+i", str(folder)], check=True)
            immutable = True
        assert not os.access(folder, os.W_OK)
        yield folder
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.chmod(stat.S_IRWXU)


def test_read_only_folder_is_refused(tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    with read_only(folder):
        status, _, stderr = bake_cli("--size", 9, "--out", folder / "x.exr")
    assert status == 2 and "is not writable" in stderr and stderr.count("\n") == 1
    assert files_in(folder) == []


def test_existing_output_needs_overwrite_and_stays_intact(tmp_path):
    out = tmp_path / "p.exr"
    assert bake_cli("--size", 9, "--seed", 1, "--out", out)[0] == 0
    before = out.read_bytes()
    status, _, stderr = bake_cli("--size", 9, "--seed", 2, "--out", out)
    assert status == 2 and "the file exists; pass --overwrite" in stderr
    assert out.read_bytes() == before
    # an existing level file is refused as well, before anything is written
    (tmp_path / "q_9.exr").write_bytes(b"keep")
    status, _, stderr = bake_cli("--size", 17, "--levels", "9,17", "--out", tmp_path / "q.exr")
    assert status == 2 and "--levels=" in stderr and "q_9.exr" in stderr
    assert files_in(tmp_path) == ["p.exr", "q_9.exr"]
    assert bake_cli("--size", 9, "--seed", 2, "--out", out, "--overwrite")[0] == 0
    assert read_exr(out)[0]["Y"].tobytes() == reference(9, 2, 1, 1).tobytes()


def test_a_failed_bake_leaves_no_partial_file_and_keeps_the_old_one(tmp_path):
    """The write fails after the heights file is complete, while the normals are written: no
    file of the bake is renamed into place, no temporary file stays, the old file is unchanged."""
    out, normal_path = tmp_path / "p.exr", tmp_path / "n.exr"
    assert bake_cli("--size", 9, "--seed", 1, "--out", out)[0] == 0
    before = out.read_bytes()
    plan = patchmap_command.plan(out=out, size=17, count="2x2", seed=5, normals=normal_path, overwrite=True)

    def fail_while_writing_normals(fraction, stage):
        if stage == f"write {normal_path.name}":
            raise OSError("disk full (simulated)")

    with pytest.raises(OSError, match="disk full"):
        patchmap_command.execute(plan, progress=fail_while_writing_normals)
    assert files_in(tmp_path) == ["p.exr"]
    assert out.read_bytes() == before


@pytest.mark.parametrize("out_existed", [False, True])
def test_a_failed_rename_puts_back_what_this_bake_renamed(tmp_path, out_existed):
    """All three files are complete; the third rename fails (its path became a folder after the
    plan). The heights and level files renamed before are put back: a file that existed has its
    old bytes, a new one is removed; no temporary or backup file stays."""
    out, normal_path = tmp_path / "p.exr", tmp_path / "n.exr"
    if out_existed:
        assert bake_cli("--size", 9, "--seed", 1, "--out", out)[0] == 0
    before = out.read_bytes() if out_existed else None
    plan = patchmap_command.plan(out=out, size=17, levels="9,17", seed=5, normals=normal_path, overwrite=True)
    assert [plan.out, *plan.level_paths.values(), plan.normals] == [out, tmp_path / "p_9.exr", normal_path]
    normal_path.mkdir()
    (normal_path / "inside").write_bytes(b"x")  # renaming a file over a non-empty folder fails
    with pytest.raises(OSError):
        patchmap_command.execute(plan)
    assert files_in(tmp_path) == (["n.exr", "p.exr"] if out_existed else ["n.exr"])
    if out_existed:
        assert out.read_bytes() == before
        assert read_exr(out)[0]["Y"].tobytes() == reference(9, 1, 1, 1).tobytes()
    assert files_in(normal_path) == ["inside"]


def test_write_all_renames_only_complete_sets(tmp_path):
    """``write_all`` itself: a writer failing on the second file leaves nothing of the set and the
    old first file untouched; a complete set replaces both files."""
    first, second = tmp_path / "a.exr", tmp_path / "b.exr"
    first.write_bytes(b"old a")

    def fail_second(index, tmp):
        tmp.write_bytes(b"new")
        if index == 1:
            raise OSError("disk full (simulated)")

    with pytest.raises(OSError, match="disk full"):
        patchmap_pipeline.write_all([first, second], fail_second)
    assert files_in(tmp_path) == ["a.exr"] and first.read_bytes() == b"old a"
    patchmap_pipeline.write_all([first, second], lambda index, tmp: tmp.write_bytes(b"new %d" % index))
    assert files_in(tmp_path) == ["a.exr", "b.exr"]
    assert (first.read_bytes(), second.read_bytes()) == (b"new 0", b"new 1")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(second.stat().st_mode) == 0o666 & ~mask  # the mode of any new file


def test_half_refuses_heights_beyond_float16_and_writes_nothing(tmp_path):
    out = tmp_path / "p.exr"
    status, stdout, stderr = bake_cli("--size", 33, "--amplitudes", "1e6,1,1,1,1", "--half", "--out", out,
                                      "--normals", tmp_path / "n.exr")
    assert status == 2 and stdout == "" and len(stderr.splitlines()) == 1, stderr
    assert stderr.startswith("bumpkit bake-patchmap: error: --half: the heights reach ")
    assert "beyond 65504, the largest float16 value" in stderr
    assert files_in(tmp_path) == []
    # the same amplitudes in float32 are written, and are beyond float16 indeed
    assert bake_cli("--size", 33, "--amplitudes", "1e6,1,1,1,1", "--out", out)[0] == 0
    heights = read_exr(out)[0]["Y"]
    assert heights.dtype == np.float32 and np.abs(heights).max() > 65520
    # the limit is where float16 rounds to infinity: 65519 still rounds to 65504
    patchmap_pipeline.check_half_range(np.array([[0, -65519]], np.float32))
    with pytest.raises(ValueError, match=r"^--half: the heights reach 6.552e\+04, beyond 65504"):
        patchmap_pipeline.check_half_range(np.array([[0, -65520]], np.float32))


def test_progress_on_stderr_only_for_long_bakes(tmp_path):
    plan = patchmap_command.plan(out=tmp_path / "p.exr", size=65, count="4x4", seed=1, normals=tmp_path / "n.exr")
    stream = io.StringIO()
    patchmap_command.execute(plan, progress=patchmap_command.StderrProgress(after=0.0, stream=stream))
    lines = stream.getvalue().splitlines()
    percents = [int(line.split()[1].rstrip("%")) for line in lines]
    assert lines[0].startswith("bake-patchmap:") and percents == sorted(percents) and percents[-1] == 100
    assert any("bake" in line for line in lines) and any("write n.exr" in line for line in lines)
    quiet = io.StringIO()
    plan = patchmap_command.plan(out=tmp_path / "q.exr", size=9)
    patchmap_command.execute(plan, progress=patchmap_command.StderrProgress(after=1.0, stream=quiet))
    assert quiet.getvalue() == ""  # a bake under a second prints nothing


@pytest.mark.blender
@pytest.mark.parametrize("half", [False, True])
def test_blender_loads_the_exr_as_float_image_with_the_same_values(tmp_path, half):
    out = tmp_path / "p.exr"
    assert bake_cli("--size", 17, "--count", "3x2", "--seed", 8, "--out", out, *(["--half"] if half else []))[0] == 0
    expected = read_exr(out)[0]["Y"].astype(np.float32)
    image = bpy.data.images.load(str(out))
    image.colorspace_settings.name = "Non-Color"
    assert image.is_float and tuple(image.size) == (51, 34)
    pixels = np.empty(51 * 34 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    rgba = pixels.reshape(34, 51, 4)[::-1]  # Blender's rows start at the bottom
    for channel in range(3):
        assert np.array_equal(rgba[..., channel], expected)
    assert np.all(rgba[..., 3] == 1)
    assert not np.array_equal(rgba[::-1, :, 0], expected)  # the flip matters
