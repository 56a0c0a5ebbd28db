# SPDX-License-Identifier: GPL-3.0-or-later
"""What the tasks of a job run besides ``bumpkit render`` and ``bake-normals``.

``farm exec``            runs one Bumpkit command with a time limit and a one-line error
``farm patchmap-part``   bakes one band of patch rows of a patchmap into a part file
``farm patchmap-merge``  joins the parts and writes the patchmap (levels, normals) as one bake
``farm collect``         checks that a job's outputs exist and lists them in outputs.txt

A patchmap splits into bands of whole patch rows or, with the ``zero`` border, into cells of
each patch row (``patchmap.split``); each part equals its rows of the whole bake bit for bit,
so the merged file equals the single-process bake.
"""

import _thread
import os
import signal
import sys
import threading
import traceback
from pathlib import Path

import numpy as np

from ..files import atomic_output

OUTPUT_LIST = "outputs.txt"
PART_ATTRIBUTE = "bumpkit_patch_rows"
TIMEOUT_STATUS = 124
GRACE_SECONDS = 60.0  # after the time limit, for the command to remove its temporary files (a long
# C call, such as compressing a big EXR, sees the interrupt only when it returns)


def run_exec(args):
    """Run ``bumpkit ARGS`` in this process; stop it after ``--timeout`` seconds."""
    argv = list(args.command)
    if argv[:1] == ["--"]:
        argv = argv[1:]
    if not argv:
        raise ValueError("COMMAND: give the Bumpkit command to run after --, e.g. -- bake-normals h.exr --out n.exr")
    name = argv[0]
    for folder in args.make_dir:
        Path(folder).mkdir(parents=True, exist_ok=True)
    expired = threading.Event()

    def stop():
        expired.set()
        _thread.interrupt_main()  # a KeyboardInterrupt lets the command's atomic writes clean up
        grace = threading.Timer(GRACE_SECONDS, lambda: (print(timeout_line(name, args.timeout), file=sys.stderr,
                                                              flush=True), os._exit(TIMEOUT_STATUS)))
        grace.daemon = True
        grace.start()

    # The interrupt is a KeyboardInterrupt only under Python's own SIGINT handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(args.timeout, stop)
    timer.daemon = True
    timer.start()
    from ..cli import main

    try:
        return main(argv)
    except KeyboardInterrupt:
        if not expired.is_set():
            raise
        print(timeout_line(name, args.timeout), file=sys.stderr, flush=True)
        os._exit(TIMEOUT_STATUS)  # the grace timer must not outlive the task
    except SystemExit as exit_:  # argparse: a usage error was already printed
        return exit_.code if isinstance(exit_.code, int) else 1
    except Exception as error:  # a bug: the traceback for the log, then the one line
        traceback.print_exc()
        print(f"bumpkit {name}: error: {type(error).__name__}: {error}", file=sys.stderr)
        return 1
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


def timeout_line(name, timeout):
    return f"bumpkit {name}: error: timed out after {timeout:g} s"


def part_path(parts_dir, index, parts):
    return Path(parts_dir) / f"part-{index:04d}-of-{parts:04d}.exr"


def run_part(args):
    from .. import patchmap_command
    from ..core import patchmap as pm
    from ..exr import write_exr

    parts_dir = Path(args.parts_dir)
    parts_dir.mkdir(parents=True, exist_ok=True)
    path = part_path(parts_dir, args.part, args.parts)
    layout = patchmap_command.plan_from_args(args, out=path, overwrite=True).layout
    parts = pm.split(layout, args.parts)
    if not 0 <= args.part < args.parts:
        raise ValueError(f"--part={args.part}: must be 0 … {args.parts - 1}")
    part = parts[args.part]
    heights = pm.bake_part(layout, part)
    # A rerun bakes the same bytes and replaces the file in one rename: reruns are idempotent.
    write_exr(path, {"Y": heights}, attributes={**layout.header(), PART_ATTRIBUTE: f"{part.first},{part.stop}"},
              compression="zip")
    print(f"baked image rows {part.first} … {part.stop - 1} of {layout.height}: {path}")
    return 0


def run_merge(args):
    from .. import patchmap_command
    from ..core import patchmap as pm
    from ..exr import read_exr

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # The outputs belong to the job (the farm command refused existing files when it wrote the
    # bundle), so a rerun of the merge replaces them.
    the_plan = patchmap_command.plan_from_args(args, out=out, normals=args.normals, overwrite=True)
    layout = the_plan.layout
    heights = np.empty((layout.height, layout.width), np.float32)
    for index, part in enumerate(pm.split(layout, args.parts)):
        path = part_path(args.parts_dir, index, args.parts)
        if not path.is_file():
            raise ValueError(f"--parts-dir={str(args.parts_dir)!r}: part {index} ({path.name}) is missing; "
                             "rerun its task")
        channels, header = read_exr(path)
        stored = header.get(PART_ATTRIBUTE)
        stored = stored.decode() if isinstance(stored, bytes) else stored
        if pm.Layout.from_header(header) != layout or stored != f"{part.first},{part.stop}":
            raise ValueError(f"--parts-dir={str(args.parts_dir)!r}: {path.name} is from another bake "
                             "(its layout or rows differ); rerun its task")
        heights[part.first:part.stop] = channels["Y"]
    result = patchmap_command.execute(the_plan, heights=heights)
    print(f"merged {args.parts} parts into {', '.join(str(p) for p in result['files'])}")
    return 0


def run_collect(args):
    out_dir = Path(args.out_dir)
    missing = [name for name in args.names if not (out_dir / name).is_file()]
    if missing:
        raise ValueError(f"--out-dir={str(out_dir)!r}: {len(missing)} output(s) missing: {', '.join(missing)}")
    with atomic_output(out_dir / OUTPUT_LIST) as tmp:
        tmp.write_text("".join(f"{name}\n" for name in args.names), encoding="utf-8")
    print(f"{len(args.names)} outputs in {out_dir}, listed in {OUTPUT_LIST}")
    return 0
