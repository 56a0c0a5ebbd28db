# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit bake-patchmap``: bake a DSPatchmap to EXR (heights "Y", optional levels and normals).

The command line of :mod:`bumpkit.addon.pipelines.patchmap`, which the sidebar operator calls too.
"""

import sys
import time

from .core import patchmap as pm
from .core.diamond_square import DEFAULT_ROUGHNESS
from .core.normals import parse_number
from .pipelines.patchmap import execute, plan


class StderrProgress:
    """Progress lines on stderr, only once a bake has run for ``after`` seconds."""

    def __init__(self, name="bake-patchmap", after=1.0, stream=None):
        self.name, self.after, self.stream = name, after, stream or sys.stderr
        self.start = time.perf_counter()
        self.last = None

    def __call__(self, fraction, stage):
        if time.perf_counter() - self.start < self.after:
            return
        percent = int(fraction * 100)
        if self.last is not None and self.last[1] == stage and percent - self.last[0] < 10 and percent < 100:
            return
        self.last = (percent, stage)
        print(f"{self.name}: {percent:3d}% {stage}", file=self.stream, flush=True)


def add_command(subparsers):
    parser = subparsers.add_parser(
        "bake-patchmap", help="bake a DSPatchmap (DiamondSquare patches) to EXR",
        description="Bake COLUMNSxROWS DiamondSquare patches of SIZE×SIZE texels side by side into one EXR "
                    "(channel Y, float32, ZIP). The layout goes into the header.")
    add_bake_options(parser)
    parser.add_argument("--normals", default=None, metavar="PATH",
                        help="also write a tangent-space normal map (RGB EXR, 4-neighbour scheme)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--out", default=None, help="the EXR file to write")
    parser.set_defaults(run=run, command_name="bake-patchmap")


def add_bake_options(parser):
    """The options of what is baked (all but the output paths), shared with ``farm bake-patchmap``."""
    # Values are checked by plan() (one error line naming the parameter), not by argparse.
    parser.add_argument("--size", default=str(pm.PARAMETERS["size"][0]),
                        help="texels per patch side, 2^m + 1 from 3 to 8193 (default 33)")
    parser.add_argument("--count", default="1x1", help="patches as COLUMNSxROWS (default 1x1)")
    parser.add_argument("--seed", default="0", help="seed of the random stream (default 0)")
    parser.add_argument("--roughness", default=None,
                        help="amplitude ratio between levels, ≥ 0; level 1 has amplitude 1 "
                             f"(default {DEFAULT_ROUGHNESS})")
    parser.add_argument("--amplitudes", default=None,
                        help="explicit amplitudes, one per level (e.g. 1,0.5,0.25 for --size 9) or one per "
                             "pass of --levels; replaces --roughness")
    parser.add_argument("--border", default="zero", help="zero (every patch border is 0) or wrap (seamless tiles)")
    parser.add_argument("--levels", default=None,
                        help="also write these coarser sizes, e.g. 9,17,33, as <out stem>_<size>.exr")
    parser.add_argument("--normal-strength", default="1.0",
                        help="height of h = 1 in texels for --normals (default 1)")
    parser.add_argument("--half", action="store_true", help="write float16 instead of float32")
    parser.add_argument("--force", action="store_true", help="allow outputs above 2 GiB")


def plan_from_args(args, *, out, normals=None, overwrite=False):
    """The :func:`plan` of parsed :func:`add_bake_options` with these output paths."""
    return plan(out=out, size=args.size, count=args.count, seed=args.seed,
                roughness=None if args.roughness is None else parse_number(args.roughness, "--roughness"),
                amplitudes=args.amplitudes, border=args.border, levels=args.levels, normals=normals,
                half=args.half, overwrite=overwrite, force=args.force,
                normal_strength=parse_number(args.normal_strength, "--normal-strength"))


def run(args):
    the_plan = plan_from_args(args, out=args.out, normals=args.normals, overwrite=args.overwrite)
    if args.roughness is not None and args.amplitudes is not None:
        print("bake-patchmap: note: --amplitudes replaces --roughness", file=sys.stderr)
    result = execute(the_plan, progress=StderrProgress())
    layout = result["layout"]
    names = ", ".join(str(p) for p in result["files"])
    print(f"baked {layout.columns}x{layout.rows} patches of {layout.size}x{layout.size} "
          f"({layout.width}x{layout.height} texels) in {result['seconds']:.2f} s: {names}")
    return 0
