# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit render``: scene scripts rendered in fresh background processes."""

import os
import shutil
import sys
from pathlib import Path

from .batch import DEFAULT_TIMEOUT, Job, render_batch
from .options import add_render_options, positive_float, positive_int, render_options


def add_command(subparsers):
    parser = subparsers.add_parser(
        "render", help="render scene scripts or .blend files headlessly into EXR or PNG files",
        description="Render scenes, each in a fresh background process. A scene script is a plain "
                    "bpy script (the scene it leaves is rendered) or defines build(scene) and ends with "
                    "render.scene_main(build); a .blend file renders its scene after unused Bumpkit data "
                    "is left out. An existing output is replaced only by a complete render.")
    parser.add_argument("scenes", nargs="+", metavar="SCENE", help="scene scripts (.py) or .blend files")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", help="output file for a single scene (.exr or .png)")
    where.add_argument("--out-dir", help="folder for several scenes: <scene name>.<format>")
    parser.add_argument("--format", choices=("exr", "png"), default="exr", help="with --out-dir (default exr)")
    add_render_options(parser)
    parser.add_argument("--blender", metavar="PATH", help="render with this Blender binary instead of the bpy module")
    parser.add_argument("--jobs", type=positive_int, default=2, help="parallel worker processes (default 2)")
    parser.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT,
                        help=f"seconds per scene before it is stopped (default {DEFAULT_TIMEOUT:g})")
    parser.set_defaults(run=run, command_name="render")


def run(args):
    if args.out and len(args.scenes) > 1:
        raise ValueError(f"--out={args.out!r}: one output file for {len(args.scenes)} scenes; use --out-dir")
    if args.out:
        if Path(args.out).suffix.lower() not in (".exr", ".png"):
            raise ValueError(f"--out={args.out!r}: the file name must end in .exr or .png")
        outs = [Path(args.out)]
    else:
        outs = [Path(args.out_dir) / f"{Path(scene).stem}.{args.format}" for scene in args.scenes]
    options = render_options(args)
    blender = check_blender(args.blender) if args.blender else None
    jobs = [Job(scene, str(out), options) for scene, out in zip(args.scenes, outs)]
    # one scene: its result line says it all; a batch shows its progress
    results = render_batch(jobs, workers=args.jobs, timeout=args.timeout, blender=blender, progress=len(jobs) > 1)
    for result in results:
        print(f"error: {result.error}" if not result.ok else f"rendered {result.job.out}",
              file=sys.stderr if not result.ok else sys.stdout)
    return 0 if all(r.ok for r in results) else 1


def check_blender(blender):
    """The Blender binary ``--blender`` names (a path, or a command on ``PATH``), checked."""
    found = shutil.which(blender)
    if found is None:
        if Path(blender).is_file() and not os.access(blender, os.X_OK):
            raise ValueError(f"--blender={blender!r}: the file is not executable")
        raise ValueError(f"--blender={blender!r}: no such file or command; give the path of a Blender binary")
    return found
