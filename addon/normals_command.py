# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit bake-normals``: a tangent-space normal map from a height image (numpy, §4.3).

The command line of :mod:`bumpkit.addon.pipelines.normals`, which the sidebar operator calls too.
"""

from .core import normals
from .files import check_output_path
from .pipelines.normals import bake, read_height


def add_command(subparsers):
    parser = subparsers.add_parser(
        "bake-normals", help="bake a tangent-space normal map from a height image",
        description="Bake a normal map from a height image with the thesis' 2-, 4- or 8-neighbour "
                    "scheme, central differences or Sobel. +X right, +Y up, +Z out of the surface.")
    parser.add_argument("height", metavar="HEIGHT", help="height image: .exr, or any image Blender loads (.png, .tif)")
    parser.add_argument("--out", required=True, help="normal map to write (.exr)")
    add_bake_options(parser)
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    parser.set_defaults(run=run, command_name="bake-normals")


def add_bake_options(parser):
    """The options of how a normal map is baked (not the paths), shared with ``farm bake-normals``."""
    parser.add_argument("--scheme", default=str(normals.DEFAULT_SCHEME),
                        help="2, 4 (default, Listing 6), 8, central or sobel")
    parser.add_argument("--strength", default="1",
                        help="height of h = 1 in texels (default 1; the thesis used 64 on 512²)")
    parser.add_argument("--texel-size", nargs=2, default=("1", "1"), metavar=("SX", "SY"),
                        help="texel width and height in the unit of --strength (default 1 1)")
    parser.add_argument("--channel", help="the height channel of an EXR (default: Y, R, or the first)")
    parser.add_argument("--encoding", choices=("signed", "unsigned"), default="signed",
                        help="signed: RGB = normal (default); unsigned: RGB = 0.5·normal + 0.5")
    parser.add_argument("--wrap", action="store_true", help="the image tiles: neighbours wrap around the edges")
    parser.add_argument("--half", action="store_true", help="write float16 instead of float32")


def check_options(args):
    """(scheme, strength, texel size) of parsed :func:`add_bake_options`, each checked."""
    scheme = normals.check_scheme(args.scheme, "--scheme")
    strength = normals.check_strength(normals.parse_number(args.strength, "--strength"), "--strength")
    texel = normals.check_texel_size([normals.parse_number(v, "--texel-size") for v in args.texel_size],
                                     "--texel-size")
    return scheme, strength, texel


def run(args):
    scheme, strength, texel = check_options(args)
    check_output_path(args.out, overwrite=args.overwrite, suffixes=(".exr",))
    height = read_height(args.height, args.channel)
    bake(height, args.out, scheme=scheme, strength=strength, texel_size=texel, wrap=args.wrap,
         encoding=args.encoding, half=args.half, overwrite=args.overwrite)
    print(f"wrote {args.out} ({height.shape[1]}×{height.shape[0]}, scheme {scheme})")
    return 0
