# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit bake-normals`` and ``bumpkit bench normals``."""

import json

import bpy
import numpy as np
import pytest

from bumpkit.addon import cli, exr
from bumpkit.addon.bench import normals as bench_normals
from bumpkit.addon.core import normals

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def height(size=20):
    rng = np.random.default_rng(5)
    return rng.random((size, size + 3)).astype(np.float32)


def bake(capsys, *args):
    status = cli.main(["bake-normals", *map(str, args)])
    return status, capsys.readouterr()


def test_bake_writes_the_numpy_normal_map(tmp_path, capsys):
    h = height()
    source, out = tmp_path / "height.exr", tmp_path / "normal.exr"
    exr.write_exr(source, {"Y": h})
    status, _ = bake(capsys, source, "--scheme", "8", "--strength", "2.5", "--wrap", "--out", out)
    assert status == 0
    channels, header = exr.read_exr(out)
    expected = normals.normal_map(h, scheme=8, strength=2.5, wrap=True)
    assert np.array_equal(channels["RGB"], expected)
    assert "scheme=8 strength=2.5" in header["bumpkit_normals"]
    status, _ = bake(capsys, source, "--scheme", "sobel", "--encoding", "unsigned", "--texel-size", "0.5", "2",
                     "--out", out, "--overwrite")
    assert status == 0
    expected = normals.normal_map(h, scheme="sobel", texel_size=(0.5, 2)) * 0.5 + 0.5
    assert np.allclose(exr.read_exr(out)[0]["RGB"], expected, atol=1e-7)


@pytest.mark.blender
def test_bake_reads_rgb_exr_and_16_bit_png(tmp_path, capsys):
    h = height(12)
    rgb = tmp_path / "rgb.exr"
    exr.write_exr(rgb, {"R": h, "G": np.zeros_like(h), "B": np.zeros_like(h)})
    assert bake(capsys, rgb, "--out", tmp_path / "a.exr")[0] == 0
    assert np.array_equal(exr.read_exr(tmp_path / "a.exr")[0]["RGB"], normals.normal_map(h))
    # a 16-bit PNG written by Blender, read back through Blender's image loading
    levels = (np.round(h * 65535) / 65535).astype(np.float32)
    image = bpy.data.images.new("png16", h.shape[1], h.shape[0], float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    rgba = np.ones(h.shape + (4,), np.float32)
    rgba[..., :3] = levels[..., None]
    image.pixels.foreach_set(rgba[::-1].ravel())
    png = tmp_path / "height.png"
    image.filepath_raw = str(png)
    image.file_format = "PNG"
    bpy.context.scene.render.image_settings.color_depth = "16"
    image.save()
    assert bake(capsys, png, "--out", tmp_path / "b.exr")[0] == 0
    got = exr.read_exr(tmp_path / "b.exr")[0]["RGB"]
    assert np.nanmax(normals.angle_deg(got, normals.normal_map(levels))) < 0.01


@pytest.mark.parametrize("args, message", [
    (["--scheme", "3"], "--scheme='3': allowed are 2, 4, 8, central, sobel"),
    (["--strength", "nan"], "--strength=nan: allowed is -1e+06 to 1e+06"),
    (["--strength", "abc"], "--strength='abc': must be a number"),
    (["--texel-size", "1", "abc"], "--texel-size='abc': must be a number"),
    (["--texel-size", "inf", "1"], "--texel-size=[inf, 1.0]: each value must be 1e-06 to 1e+06"),
    (["--strength", "1e9"], "--strength=1000000000.0: allowed is -1e+06 to 1e+06"),
    (["--texel-size", "0", "1"], "--texel-size=[0.0, 1.0]: each value must be 1e-06 to 1e+06"),
    (["--channel", "Q"], "--channel='Q': the file has Y"),
])
def test_bad_arguments_are_one_line_errors_and_write_nothing(tmp_path, capsys, args, message):
    source = tmp_path / "height.exr"
    exr.write_exr(source, {"Y": height(4)})
    status, captured = bake(capsys, source, "--out", tmp_path / "n.exr", *args)
    assert status == 2 and captured.err.startswith(f"bumpkit bake-normals: error: {message}")
    assert captured.err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["height.exr"]


def test_existing_output_and_missing_input_are_refused_before_work(tmp_path, capsys):
    out = tmp_path / "n.exr"
    out.write_bytes(b"keep")
    status, captured = bake(capsys, tmp_path / "missing.exr", "--out", out)
    assert status == 2 and "pass --overwrite" in captured.err
    status, captured = bake(capsys, tmp_path / "missing.exr", "--out", out, "--overwrite")
    assert status == 2 and "HEIGHT=" in captured.err and "no such file" in captured.err
    status, captured = bake(capsys, tmp_path / "missing.exr", "--out", tmp_path / "n.png")
    assert status == 2 and "must end in one of .exr" in captured.err
    assert out.read_bytes() == b"keep"


@pytest.mark.render
def test_bench_quick_rows(tmp_path, capsys):
    out = tmp_path / "normals.json"
    assert cli.main(["bench", "normals", "--quick", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    rows = {(r["backend"], r["variant"].split(",")[0], r["params"]["field"]): r["metrics"] for r in report["rows"]}
    assert len(rows) == len(report["rows"]) == 2 * (3 * len(normals.SCHEMES) + 1)
    assert ("blender", "bump node", "smooth") in rows and ("nodes", "scheme sobel", "hard") in rows
    assert all(m["nan_pixels"] == 0 for m in rows.values())
    for field in ("smooth", "hard"):
        for scheme in normals.SCHEMES:  # the node group and OSL compute what numpy computes
            a = rows[("numpy", f"scheme {scheme}", field)]
            for backend in ("nodes", "osl"):
                b = rows[(backend, f"scheme {scheme}", field)]
                assert abs(a["angle_error_deg_p95"] - b["angle_error_deg_p95"]) < 1e-3
                assert abs(a["angle_error_deg_mean"] - b["angle_error_deg_mean"]) < 1e-4
    hard = rows[("numpy", "scheme 4", "hard")]
    assert hard["edge_angle_error_deg_mean"] > 5 * hard["angle_error_deg_mean"]  # the creases dominate
    smooth = {v: m["angle_error_deg_mean"] for (b, v, f), m in rows.items() if f == "smooth" and b != "numpy"}
    assert smooth["scheme 4"] < smooth["scheme 2"] / 10 and smooth["scheme 4"] < smooth["bump node"] / 10
    assert smooth["bump node"] < 2.0  # the Bump node's Distance matches the relief (else tens of degrees)


def test_bench_fields_have_the_stated_gradients():
    """The analytic gradients agree with finite differences of the heights (away from creases)."""
    for make in (bench_normals.smooth_field, bench_normals.hard_field):
        h, du, dv = make(256)
        gu = np.gradient(h.astype(np.float64), 1 / 256, axis=1)[1:-1, 1:-1]
        gv = -np.gradient(h.astype(np.float64), 1 / 256, axis=0)[1:-1, 1:-1]
        same = np.ones((254, 254), bool)  # pixels whose 3×3 neighbourhood has one analytic gradient
        for field in (du, dv):
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    shifted = field[1 + dr:255 + dr, 1 + dc:255 + dc]
                    same &= np.abs(shifted - field[1:-1, 1:-1]) < 0.2
        assert same.mean() > 0.9
        assert np.abs(gu - du[1:-1, 1:-1])[same].max() < 0.01
        assert np.abs(gv - dv[1:-1, 1:-1])[same].max() < 0.01
