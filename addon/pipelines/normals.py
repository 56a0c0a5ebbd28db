# SPDX-License-Identifier: GPL-3.0-or-later
"""Baking a tangent-space normal map from a height image (numpy, §4.3), for the command line
(``bumpkit bake-normals``, the render farm) and the sidebar operator alike.

Reads an EXR (channel Y, R or the first one) or, through Blender's image loading, any image
Blender reads (PNG 8/16-bit, TIFF, …; its first channel, as stored, no colour transform).
Writes an EXR with channels R, G, B = the normal's X, Y, Z (signed; ``encoding="unsigned"``
stores 0.5·n + 0.5 for Blender's Normal Map node), atomically. Parameters are named as the
command line names them (``--scheme``).
"""

from pathlib import Path

import numpy as np

from ..core import normals
from ..files import check_output_path

HEIGHT_CHANNELS = ("Y", "R", "Z", "H", "height")
NORMALS_SHARE = 0.8  # of a bake's progress; the EXR write takes the rest


def read_height(path, channel=None):
    """The height image at ``path`` as float32 (H, W), row 0 at the top."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"HEIGHT={str(path)!r}: no such file")
    if path.suffix.lower() == ".exr":
        from ..exr import read_exr

        try:
            channels, _ = read_exr(path)
        except (OSError, RuntimeError) as error:
            raise ValueError(f"HEIGHT={str(path)!r}: cannot read the EXR ({error})") from None
        planes = {}
        for name, pixels in channels.items():  # RGB(A) groups come as (H, W, C)
            if pixels.ndim == 3:  # e.g. "RGB" or "layer.RGBA"
                prefix, _, letters = name.rpartition(".")
                prefix = prefix + "." if prefix else ""
                if len(letters) != pixels.shape[2]:
                    letters = "RGBA"[:pixels.shape[2]]
                for index, letter in enumerate(letters):
                    planes[prefix + letter] = pixels[..., index]
            else:
                planes[name] = pixels
        if channel is not None:
            if channel not in planes:
                raise ValueError(f"--channel={channel!r}: the file has {', '.join(sorted(planes))}")
            return np.asarray(planes[channel], np.float32)
        for name in HEIGHT_CHANNELS:
            if name in planes:
                return np.asarray(planes[name], np.float32)
        return np.asarray(planes[sorted(planes)[0]], np.float32)
    return _read_with_blender(path)


def _read_with_blender(path):
    try:
        import bpy
    except ImportError:
        raise ValueError(f"HEIGHT={str(path)!r}: reading {path.suffix or 'this'} files needs Blender (bpy); use .exr") from None
    try:
        image = bpy.data.images.load(str(path), check_existing=False)
    except RuntimeError as error:
        raise ValueError(f"HEIGHT={str(path)!r}: Blender cannot load it ({error})") from None
    try:
        from ..images import first_channel

        image.colorspace_settings.name = "Non-Color"  # data: no sRGB decoding
        return first_channel(image, param="HEIGHT")
    finally:
        bpy.data.images.remove(image)


def bake(height, out, *, scheme=normals.DEFAULT_SCHEME, strength=1.0, texel_size=(1.0, 1.0), wrap=False,
         encoding="signed", half=False, overwrite=False, progress=None):
    """Bake the normal map of ``height`` ((H, W) array, row 0 at the top) into the EXR ``out``.

    Every parameter is checked before any work; the file appears only when complete. Returns
    the normals (H, W, 3) as written. ``progress(fraction, stage)`` (fraction 0 … 1, rising)
    follows the work: "normals" band by band, then "write".
    """
    scheme = normals.check_scheme(scheme, "--scheme")
    strength = normals.check_strength(strength, "--strength")
    texel = normals.check_texel_size(texel_size, "--texel-size")
    if encoding not in ("signed", "unsigned"):
        raise ValueError(f"--encoding={encoding!r}: allowed are 'signed' and 'unsigned'")
    out = check_output_path(out, overwrite=overwrite, suffixes=(".exr",))
    report = progress or (lambda fraction, stage: None)
    normal = normals.normal_map(height, scheme=scheme, strength=strength, wrap=wrap, texel_size=texel,
                                progress=lambda fraction: report(NORMALS_SHARE * fraction, "normals"))
    if encoding == "unsigned":
        normal = normal * np.float32(0.5) + np.float32(0.5)
    from ..exr import write_exr

    attributes = {"bumpkit_normals": f"scheme={scheme} strength={strength!r} texel_size={texel[0]!r},{texel[1]!r} "
                                     f"wrap={int(wrap)} encoding={encoding} space=tangent +X right +Y up"}
    write_exr(out, {"R": normal[..., 0], "G": normal[..., 1], "B": normal[..., 2]}, attributes=attributes, half=half)
    report(1.0, "write")
    return normal
