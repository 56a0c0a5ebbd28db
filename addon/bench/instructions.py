# SPDX-License-Identifier: GPL-3.0-or-later
"""Instructions per sample of the tracer's shaders in Cycles, counted by callgrind.

``python -m bumpkit.addon.bench.instructions [variant …]`` renders each variant of
:data:`VARIANTS` (default: all) in its own process under ``valgrind --tool=callgrind``: Cycles on
the CPU with one render thread, collecting only inside the path-tracing kernel
(``*integrator_megakernel*``), so neither the machine's load nor the shader's compile, the scene's
sync or Python count. The scene is the early-out bench's fBm 256² plane at 45° (orthographic,
``PIXELS`` pixels, ``SAMPLES`` samples; ``--view`` and ``--relief`` choose another of its views and
reliefs); the figure is the kernel's instructions over pixels ×
samples, and every variant's ratio to linear 32 + secant's chain. Needs ``valgrind`` on PATH; a
variant takes about half a minute to two minutes (bpy starting under valgrind).
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

from .cone import LINEAR

RELIEF, VIEW = "fbm256", 45.0
PIXELS = 37 * 28
SAMPLES = 2
KERNEL = "*integrator_megakernel*"


def _variants():
    """{name: (steps, search, cone kind, Min Steps, stops, refinement, cone skip steps)} measured by default."""
    from ...node_groups.pom import early_out_stops, hit_stops

    steps, search, _, least = LINEAR
    return {"plain UV": None,
            "linear 32 + secant, one chain": (steps, search, None, least, (), "secant", 0),
            "the same, POM interpolation only": (steps, search, None, least, (), "pom", 0),
            "the same, no refinement": (steps, search, None, least, (), "none", 0),
            "16 stages, no refinement (Min Steps 4)": (16, search, None, 4, (), "none", 0),
            "1 stage, no refinement (Min Steps 1)": (1, search, None, 1, (), "none", 0),
            "branches, first stops (8, 12, 16, 20)": (steps, search, None, least, early_out_stops(steps), "secant", 0),
            "branches, 4 hit stops (3, 8, 12, 18)": (steps, search, None, least, hit_stops(steps, 4), "secant", 0),
            "branches, 8 hit stops": (steps, search, None, least, hit_stops(steps), "secant", 0),
            "cone skip, one chain": (steps, search, "conservative", least, (), "secant", 1),
            "cone skip, branches, 8 hit stops": (steps, search, "conservative", least, hit_stops(steps), "secant", 1),
            "cone skip 2 steps, branches, 8 hit stops":
                (steps, search, "conservative", least, hit_stops(steps), "secant", 2),
            "cone skip 2 steps, branches, 8 hit stops, POM only":
                (steps, search, "conservative", least, hit_stops(steps), "pom", 2),
            "cone skip 2 steps, branches, 8 stops placed for fBm 256² at 70°":
                (steps, search, "conservative", least, (4, 5, 6, 7, 8, 10, 12, 16), "secant", 2),
            "cone search 16 (Min Steps 4), one chain": (16, "cone", "conservative", 4, (), "secant", 0),
            "cone search 24 (Min Steps 6), one chain": (24, "cone", "conservative", 6, (), "secant", 0),
            "cone search 20 (Min Steps 5), branches, 8 hit stops":
                (20, "cone", "conservative", 5, hit_stops(20), "secant", 0)}


def _render_child(name, view, out, relief_name=RELIEF):
    """In the process under callgrind: build the scene and variant ``name``, render once."""
    import bpy

    from .. import render
    from .cone import _plain_uv, traced_image
    from .pom import _clear_scene, framed_camera, node_material, relief_named

    render.reset()
    relief = relief_named(relief_name)
    _clear_scene()
    plane = render.uv_plane(size=2.0, name="Relief")
    _, resolution = framed_camera("ortho", view, PIXELS)
    bpy.context.view_layer.update()
    variant = _variants()[name]
    if variant is None:
        material = _plain_uv(plane)
        plane.data.materials.clear()
        plane.data.materials.append(material)
    else:
        steps, search, kind, least, stops, refinement, cone_skip = variant
        node_material(plane, traced_image(relief, search, kind), steps, refinement, search=search, min_steps=least,
                      stops=stops,
                      cone_skip=relief.blender_cone_ratios(kind) if cone_skip else None,
                      cone_skip_steps=max(cone_skip, 1))
    scene = bpy.context.scene
    scene.render.threads_mode = "FIXED"
    scene.render.threads = 1
    render.render(resolution=resolution, samples=SAMPLES)
    with open(out, "w", encoding="utf-8") as file:
        json.dump({"resolution": list(resolution)}, file)


def callgrind(counts):
    """The command prefix that runs a process under callgrind, counting only inside the
    path-tracing kernel (``KERNEL``), its counts written to ``counts``."""
    return ["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--toggle-collect={KERNEL}",
            f"--callgrind-out-file={counts}"]


def total_instructions(callgrind_out):
    """The instructions collected (the file's ``totals:`` or ``summary:`` line)."""
    with open(callgrind_out, encoding="utf-8") as file:
        for line in file:
            match = re.match(r"(totals|summary):\s+(\d+)", line)
            if match:
                return int(match.group(2))
    raise ValueError(f"{callgrind_out}: no totals line")


def measure(name, view=VIEW, relief=RELIEF):
    """Instructions per sample of variant ``name`` at ``view`` degrees on ``relief`` (one process under
    callgrind)."""
    if shutil.which("valgrind") is None:
        raise ValueError("valgrind: not found on PATH; install it to count instructions")
    with tempfile.TemporaryDirectory(prefix="bumpkit-callgrind-") as folder:
        out, counts = os.path.join(folder, "render.json"), os.path.join(folder, "callgrind.out")
        command = [*callgrind(counts), sys.executable, "-m", "bumpkit.addon.bench.instructions",
                   "--child", name, "--view", str(view), "--relief", relief, "--out", out]
        done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode:
            raise RuntimeError(f"variant {name!r} under callgrind failed:\n{done.stderr[-3000:]}")
        with open(out, encoding="utf-8") as file:
            width, height = json.load(file)["resolution"]
        return total_instructions(counts) / (width * height * SAMPLES)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bumpkit.addon.bench.instructions",
                                     description="Instructions per sample of the tracer's shaders (callgrind).")
    parser.add_argument("variants", nargs="*", help="names of the variants (default: all)")
    parser.add_argument("--view", type=float, default=VIEW, help="view angle in degrees (default 45)")
    parser.add_argument("--relief", default=RELIEF, help=f"relief of the bench (default {RELIEF})")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _render_child(args.child, args.view, args.out, args.relief)
        return 0
    known = _variants()
    names = args.variants or list(known)
    unknown = [name for name in names if name not in known]
    if unknown:
        raise SystemExit(f"variants={unknown!r}: allowed are {', '.join(map(repr, known))}")
    chain = None
    for name in names:
        per_sample = measure(name, args.view, args.relief)
        if name == "linear 32 + secant, one chain":
            chain = per_sample
        ratio = f" {per_sample / chain:.2f}" if chain else ""
        print(f"| {name} | {per_sample:,.0f} |{ratio}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
