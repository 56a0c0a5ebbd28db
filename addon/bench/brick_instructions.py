# SPDX-License-Identifier: GPL-3.0-or-later
"""Instructions per sample of the brick wall's Cycles shaders, counted by callgrind.

    python -m bumpkit.addon.bench.brick_instructions [--cases wall,chain] [--resolution 32]

The cost bench's scene (``cost._scene``) at ``--resolution``², one render thread, no denoising
or adaptive sampling. valgrind's callgrind counts the instructions of the path-tracing kernel
only (``--toggle-collect``), so neither the shader's compile, the scene's sync nor the machine's
load counts; a case's figure is its render at ``SAMPLES[1]`` samples less the one at
``SAMPLES[0]``, per pixel and sample, printed with its excess over a plain Principled BSDF.
The cases are the wall at the sidebar's defaults and parts of its early-out tree (:data:`CASES`).
Needs valgrind (with callgrind_control) on PATH; one run of all cases takes about two minutes.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .instructions import callgrind, total_instructions

SAMPLES = (1, 9)
CASES = {
    "principled": "a plain Principled BSDF",
    "untraced": "brick colour untraced (brick group at the surface UV, Principled)",
    "stop0": "stop 0 alone (its hit shaded, no test)",
    "stop0_test": 'stop 0 and its quick test ("Quick 0"), a plain BSDF for the rest',
    "stop0_exact": 'stop 0 and both its tests ("Quick 0", "Go 0"), a plain BSDF for the rest',
    "stops01_test": "stops 0 and 1 and their tests, a plain BSDF for the rest",
    "wall": "early-out tree (the wall)",
    "chain": "one chain of five stages",
}


def _cycles_output(material):
    return next(n for n in material.node_tree.nodes
                if n.bl_idname == "ShaderNodeOutputMaterial" and n.target == "CYCLES")


def _mixes(output):
    """The Mix Shaders of Cycles' early-out tree from ``output`` on, each the next one's second input."""
    mixes, node = [], output.inputs["Surface"].links[0].from_node
    while node.bl_idname == "ShaderNodeMixShader":
        mixes.append(node)
        node = node.inputs[2].links[0].from_node
    return mixes


def _plain_bsdf(tree):
    return tree.nodes.new("ShaderNodeBsdfPrincipled").outputs["BSDF"]


def build(case, plane):
    """The material of ``case`` on ``plane``: the sidebar's wall, its Cycles tree cut as named."""
    import bpy

    from .. import compat
    from . import cost

    if case == "principled":
        material = compat.new_material(case)
        cost._plain(material.node_tree)
    elif case == "untraced":
        from ...node_groups.brick import ensure as brick_group

        material = compat.new_material(case)
        bsdf, _ = cost._plain(material.node_tree)
        tree = material.node_tree
        brick = tree.nodes.new("ShaderNodeGroup")
        brick.node_tree = brick_group("Untraced Brick", **cost._brick_values())
        tree.links.new(cost._surface_uv_socket(tree), brick.inputs["UV"])
        tree.links.new(brick.outputs["Color"], bsdf.inputs["Base Color"])
        roughness = tree.nodes.new("ShaderNodeMath")
        roughness.operation = "MULTIPLY_ADD"
        tree.links.new(brick.outputs["Mask"], roughness.inputs[0])
        roughness.inputs[1].default_value, roughness.inputs[2].default_value = -0.2, 0.95
        tree.links.new(roughness.outputs[0], bsdf.inputs["Roughness"])
    else:
        plane.data.materials.clear()
        material, _ = cost.build_case("brick_wall", plane)
        material = material.copy()  # the next case rebuilds the generator's own material
        material.name = case
        tree = material.node_tree
        output = _cycles_output(material)
        mixes = _mixes(output)  # the first: factor "Quick 0", 1: stop 0's BSDF
        if case == "stop0":
            tree.links.new(mixes[0].inputs[1].links[0].from_socket, output.inputs["Surface"])
        elif case == "stop0_test":
            tree.links.new(_plain_bsdf(tree), mixes[0].inputs[2])
        elif case in ("stop0_exact", "stops01_test"):
            factor = "Go 0" if case == "stop0_exact" else "Go 1"
            mix = next(m for m in mixes if m.inputs[0].links[0].from_socket.name == factor)
            tree.links.new(_plain_bsdf(tree), mix.inputs[2])
        elif case == "chain":
            eevee = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.target == "EEVEE")
            tree.links.new(eevee.inputs["Surface"].links[0].from_socket, output.inputs["Surface"])
        elif case != "wall":
            raise ValueError(f"case={case!r}: allowed are {', '.join(CASES)}")
    bpy.context.view_layer.update()
    return material


def _child(cases, resolution, labels_path):
    """Inside valgrind: render each case at each of :data:`SAMPLES` after a warm-up render,
    marking a dump after each; writes the dumps' labels in order to ``labels_path``."""
    import bpy

    from . import cost

    plane = cost._scene((resolution, resolution))
    scene = bpy.context.scene
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.render.threads_mode = "FIXED"
    scene.render.threads = 1
    materials = {case: build(case, plane) for case in cases}

    def mark():  # callgrind writes the counts so far (its next numbered file) and starts from zero
        subprocess.run(["callgrind_control", "--dump", str(os.getpid())], check=True, capture_output=True)

    labels = []  # labels[i]: the render between mark i and mark i + 1 (None: a warm-up)
    mark()
    for case, material in materials.items():
        plane.data.materials.clear()
        plane.data.materials.append(material)
        # the warm-up compiles the shader; then the renders counted
        for samples, label in ((SAMPLES[0], None), *((n, [case, n]) for n in SAMPLES)):
            scene.cycles.samples = samples
            bpy.ops.render.render(write_still=False)
            mark()
            labels.append(label)
    Path(labels_path).write_text(json.dumps(labels), encoding="utf-8")


def measure(cases, resolution=32, keep=None):
    """{case: instructions per pixel and sample} (see the module's docstring)."""
    unknown = [case for case in cases if case not in CASES]
    if unknown:
        raise ValueError(f"--cases: {', '.join(unknown)} unknown; allowed are {', '.join(CASES)}")
    if shutil.which("valgrind") is None:
        raise RuntimeError("valgrind not found on PATH: this measurement runs Blender under callgrind")
    with tempfile.TemporaryDirectory(prefix="bumpkit-callgrind-") as folder:
        folder = Path(keep or folder)
        folder.mkdir(parents=True, exist_ok=True)
        labels_path = folder / "labels.json"
        labels_path.unlink(missing_ok=True)  # a kept folder's labels of an earlier run
        command = [*callgrind(f"{folder}/callgrind.out"), sys.executable, "-m", f"{__package__}.brick_instructions",
                   "--child", str(labels_path), "--cases", ",".join(cases), "--resolution", str(resolution)]
        done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        if done.returncode != 0 or not labels_path.is_file():
            raise RuntimeError(f"the render under callgrind failed ({done.returncode}): {done.stderr[-2000:]}")
        labels = json.loads(labels_path.read_text(encoding="utf-8"))
        # dump k (numbered from 1) holds the counts since dump k − 1
        counts = {}
        for k, label in enumerate(labels, start=2):
            if label is not None:
                counts.setdefault(label[0], {})[label[1]] = total_instructions(folder / f"callgrind.out.{k}")
    low, high = SAMPLES
    return {case: (runs[high] - runs[low]) / ((high - low) * resolution * resolution) for case, runs in counts.items()}


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bumpkit.addon.bench.brick_instructions", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)}")
    parser.add_argument("--resolution", type=int, default=32, help="pixels per side (default 32)")
    parser.add_argument("--keep", help="keep callgrind's files in this folder")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    cases = [case.strip() for case in args.cases.split(",") if case.strip()]
    if args.child:
        _child(cases, args.resolution, args.child)
        return 0
    try:
        per_sample = measure(cases, args.resolution, args.keep)
    except (ValueError, RuntimeError) as error:
        print(error, file=sys.stderr)
        return 2
    base = per_sample.get("principled")
    for case, value in per_sample.items():
        excess = f"  {value - base:+9.0f} above a plain Principled" if base is not None else ""
        print(f"{case:14s} {value:9.0f} instructions per sample{excess}   {CASES[case]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
