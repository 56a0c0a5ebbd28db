# SPDX-License-Identifier: GPL-3.0-or-later
"""EXR reading and writing, the Blender fallback writer, atomic writes and output checks."""

import os

import bpy
import numpy as np
import pytest

from bumpkit.addon import exr
from bumpkit.addon.files import atomic_output, check_output_path

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def test_round_trip_float32_and_half_with_attributes(tmp_path):
    rng = np.random.default_rng(3)
    height = rng.standard_normal((5, 7)).astype(np.float32)
    path = tmp_path / "h.exr"
    exr.write_exr(path, {"Y": height}, attributes={"bumpkit_seed": 7, "bumpkit_border": "zero"})
    channels, header = exr.read_exr(path)
    assert np.array_equal(channels["Y"], height)
    assert header["bumpkit_seed"] == 7 and header["bumpkit_border"] == "zero"
    exr.write_exr(path, {"Y": height}, half=True)
    channels, _ = exr.read_exr(path)
    assert channels["Y"].dtype == np.float16
    assert np.allclose(channels["Y"], height, rtol=2**-10, atol=2**-14)


def test_bad_channels_and_compression_are_refused(tmp_path):
    with pytest.raises(ValueError, match="channels"):
        exr.write_exr(tmp_path / "a.exr", {"R": np.zeros((2, 2)), "G": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="compression='lzma'"):
        exr.write_exr(tmp_path / "a.exr", {"Y": np.zeros((2, 2))}, compression="lzma")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "keep.exr"
    good = np.ones((4, 4), np.float32)
    exr.write_exr(path, {"Y": good})
    with pytest.raises(ValueError, match=r"attributes\['bad'\]"):
        exr.write_exr(path, {"Y": good * 2}, attributes={"bad": object()})
    with pytest.raises(RuntimeError):  # a failure inside the writer itself
        exr.write_exr(path, {"Y": good * 2}, attributes={"channels": "not a channel list"})
    assert np.array_equal(exr.read_exr(path)[0]["Y"], good)
    assert [p.name for p in tmp_path.iterdir()] == ["keep.exr"]


@pytest.mark.blender
def test_blender_fallback_writer_when_openexr_is_missing(tmp_path, monkeypatch, caplog):
    """Inside a Blender without OpenEXR the bake still writes, with Blender's writer and a note."""
    values = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)
    monkeypatch.setattr(exr, "OpenEXR", None)
    monkeypatch.setattr(exr, "_import_error", ImportError("No module named 'OpenEXR'"), raising=False)
    path = tmp_path / "fallback.exr"
    assert exr.write_exr(path, {"Y": values}) is False
    assert "OpenEXR is not importable" in caplog.text
    monkeypatch.undo()
    channels, _ = exr.read_exr(path)
    rgb = np.stack([channels[k] for k in ("R", "G", "B")], -1) if "R" in channels else channels["RGBA"][..., :3]
    assert np.allclose(rgb, values[..., None], atol=1e-6)  # row 0 stays the top row
    assert not bpy.data.images  # the temporary image data-block is gone


def test_check_output_path_names_the_parameter(tmp_path):
    assert check_output_path(tmp_path / "new.exr", param="--out").name == "new.exr"
    with pytest.raises(ValueError, match=r"--out=.*does not exist"):
        check_output_path(tmp_path / "missing" / "x.exr")
    (tmp_path / "old.exr").write_bytes(b"x")
    with pytest.raises(ValueError, match="--overwrite"):
        check_output_path(tmp_path / "old.exr")
    assert check_output_path(tmp_path / "old.exr", overwrite=True)
    with pytest.raises(ValueError, match=r"one of \.exr"):
        check_output_path(tmp_path / "x.png", suffixes=(".exr",))
    readonly = tmp_path / "ro"
    readonly.mkdir()
    readonly.chmod(0o500)
    try:
        if not os.access(readonly, os.W_OK):  # root may write anywhere
            with pytest.raises(ValueError, match="not writable"):
                check_output_path(readonly / "x.exr")
    finally:
        readonly.chmod(0o700)


@pytest.mark.parametrize("compression", exr.COMPRESSIONS)
def test_every_compression_writes(tmp_path, compression):
    values = np.arange(64, dtype=np.float32).reshape(8, 8) / 64
    exr.write_exr(tmp_path / "c.exr", {"Y": values}, compression=compression)
    lossy = compression in ("b44", "dwaa", "pxr24")
    assert np.allclose(exr.read_exr(tmp_path / "c.exr")[0]["Y"], values, atol=1e-2 if lossy else 0)


def test_written_files_have_ordinary_permissions(tmp_path):
    exr.write_exr(tmp_path / "p.exr", {"Y": np.zeros((2, 2))})
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "p.exr").stat().st_mode & 0o777 == 0o666 & ~mask


def test_atomic_output_removes_the_temporary_file_on_error(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_output(tmp_path / "x.exr") as tmp:
            tmp.write_bytes(b"partial")
            raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []
