# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit farm``: write render batches and bakes as OpenJD job bundles, run them locally.

``farm render|bake-patchmap|bake-normals`` check everything, then write the bundle folder
(``--bundle``); ``--run-local`` then runs it here. The other subcommands are what the tasks run.
"""

import argparse
import tempfile
from pathlib import Path

from ..render.batch import DEFAULT_TIMEOUT
from ..render.options import add_render_options, positive_float, positive_int, resolution
from . import bundle as jb
from . import local, tasks

SCENES = "scenes"
INPUTS = "inputs"
PART_TEXELS = 2**24  # the default split: about 16 M texels (64 MiB of float32) per part
DEFAULT_BAKE_TIMEOUT = 3600


def added_options(parser, add):
    """Call ``add(parser)``; return the argparse actions it added (to forward them to a task)."""
    before = len(parser._actions)
    add(parser)
    return parser._actions[before:]


def option_argv(actions, args):
    """The command-line options that reproduce the values ``args`` holds for ``actions``."""
    argv = []
    for action in actions:
        value = getattr(args, action.dest)
        flag = action.option_strings[-1]
        if isinstance(action, argparse._StoreTrueAction):
            argv += [flag] if value else []
        elif isinstance(action, argparse._AppendAction):
            for item in value or ():
                argv += [flag, str(item)]
        elif value is None:  # defaults are forwarded too: the workers' Bumpkit may have other defaults
            continue
        elif action.type is resolution:
            argv += [flag, f"{value[0]}x{value[1]}"]
        elif isinstance(value, (list, tuple)):
            argv += [flag, *map(str, value)]
        else:
            argv += [flag, str(value)]
    for item in argv:
        if "{{" in item or "}}" in item:
            raise ValueError(f"{item!r}: option values may not contain '{{{{' or '}}}}' (OpenJD format strings)")
    return argv


def add_bundle_options(parser, *, timeout, what):
    parser.add_argument("--bundle", required=True, metavar="DIR", help="the job bundle folder to write")
    parser.add_argument("--out-dir", metavar="DIR",
                        help=f"where the job writes its {what} (default: {jb.DEFAULT_OUTPUT}/ in the bundle); "
                             "the job parameter OutputDir")
    parser.add_argument("--python", default="python3",
                        help="the workers' Python with Bumpkit (job parameter Python, default python3)")
    parser.add_argument("--timeout", type=positive_int, default=timeout,
                        help=f"seconds per task before it fails (job parameter Timeout, default {timeout})")
    parser.add_argument("--name", help="the job's name")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the bundle's template and the job's existing outputs")
    parser.add_argument("--run-local", action="store_true",
                        help="then run the bundle on this machine through openjd run (openjd-cli)")


def add_command(subparsers):
    parser = subparsers.add_parser(
        "farm", help="write render batches and bakes as Open Job Description job bundles for render farms",
        description="Write an Open Job Description job bundle (template.yaml, jobtemplate-2023-09) whose tasks "
                    "run Bumpkit's own commands, for a farm that runs OpenJD (e.g. deadline bundle submit DIR), "
                    "or run it on this machine with --run-local.")
    commands = parser.add_subparsers(title="farm commands", metavar="COMMAND", required=True)

    render = commands.add_parser("render", help="one task per scene: python -m bumpkit render SCENE",
                                 description="A job with one task per scene (a copy of each goes into the bundle).")
    render.add_argument("scenes", nargs="+", metavar="SCENE", help="scene scripts (.py) or .blend files")
    render.add_argument("--format", choices=("exr", "png"), default="exr", help="output format (default exr)")
    render_actions = added_options(render, add_render_options)
    render.add_argument("--blender", default="", metavar="PATH",
                        help="the workers' Blender binary (job parameter Blender; default: the bpy module)")
    add_bundle_options(render, timeout=int(DEFAULT_TIMEOUT), what="renders")
    render.set_defaults(run=lambda args: write_render(args, render_actions), command_name="farm render")

    from .. import normals_command, patchmap_command

    patchmap = commands.add_parser(
        "bake-patchmap", help="a patchmap bake split into parts of patch rows, merged by a final task",
        description="A job that bakes a DSPatchmap in parts (bands of patch rows) and merges them into the file "
                    "the single-process bake-patchmap writes, bit for bit.")
    patchmap_actions = added_options(patchmap, patchmap_command.add_bake_options)
    patchmap.add_argument("--out", required=True, help="file name of the patchmap in the output folder (.exr)")
    patchmap.add_argument("--normals", help="also write this normal map (file name in the output folder)")
    patchmap.add_argument("--parts", type=positive_int,
                          help=f"tasks to split the bake into: 1 … rows (bands of patch rows), or, with the zero "
                               f"border, rows × 2, 4, 8, … (cells of each patch row); default: about "
                               f"{PART_TEXELS // 2**20} M texels each")
    add_bundle_options(patchmap, timeout=DEFAULT_BAKE_TIMEOUT, what="patchmap")
    patchmap.set_defaults(run=lambda args: write_patchmap(args, patchmap_actions), command_name="farm bake-patchmap")

    normal = commands.add_parser("bake-normals", help="one task per height image: python -m bumpkit bake-normals",
                                 description="A job with one normal-map bake per height image (copied into the "
                                             "bundle), writing <name>_normals.exr, listed by a final task.")
    normal.add_argument("heights", nargs="+", metavar="HEIGHT", help="height images (.exr, or .png/.tif with bpy)")
    normal_actions = added_options(normal, normals_command.add_bake_options)
    add_bundle_options(normal, timeout=DEFAULT_BAKE_TIMEOUT, what="normal maps")
    normal.set_defaults(run=lambda args: write_normals(args, normal_actions), command_name="farm bake-normals")

    run = commands.add_parser("run-local", help="run a job bundle on this machine through openjd run",
                              description="Run every task of a job bundle through openjd run (openjd-cli), each in "
                                          "its own session, so a failing task fails alone. Logs go to logs/.")
    run.add_argument("bundle", metavar="BUNDLE", help="the job bundle folder")
    run.add_argument("--retry-failed", action="store_true", help="run only the tasks that did not complete")
    run.add_argument("--job-param", "-p", action="append", metavar="NAME=VALUE",
                     help="a job parameter value (default Python: this Python); repeatable")
    run.set_defaults(run=run_local, command_name="farm run-local")

    execute = commands.add_parser("exec", help="(a task) run a Bumpkit command with a time limit",
                                  description="Run 'bumpkit COMMAND …' in this process; after --timeout seconds it "
                                              "is stopped with a one-line error.")
    execute.add_argument("--timeout", type=positive_float, required=True, help="seconds")
    execute.add_argument("--make-dir", action="append", default=[], metavar="DIR",
                         help="create this folder first (e.g. the output folder on a fresh worker); repeatable")
    execute.add_argument("command", nargs=argparse.REMAINDER, metavar="-- COMMAND ...")
    execute.set_defaults(run=tasks.run_exec, command_name="farm exec")

    for name, run_part, text in (("patchmap-part", tasks.run_part, "bake one part of a split patchmap"),
                                 ("patchmap-merge", tasks.run_merge, "merge the parts of a split patchmap")):
        sub = commands.add_parser(name, help=f"(a task) {text}", description=text.capitalize() + ".")
        patchmap_command.add_bake_options(sub)
        sub.add_argument("--parts", type=positive_int, required=True, help="the number of parts")
        sub.add_argument("--parts-dir", required=True, help="folder of the part files")
        if name == "patchmap-part":
            sub.add_argument("--part", type=int, required=True, help="this part, 0 … parts − 1")
        else:
            sub.add_argument("--out", required=True, help="the patchmap EXR to write")
            sub.add_argument("--normals", help="also write this normal map")
        sub.set_defaults(run=run_part, command_name=f"farm {name}")

    collect = commands.add_parser("collect", help="(a task) check a job's outputs and list them",
                                  description=f"Check that every NAME exists in --out-dir; list them in "
                                              f"{tasks.OUTPUT_LIST}.")
    collect.add_argument("--out-dir", required=True)
    collect.add_argument("names", nargs="+", metavar="NAME")
    collect.set_defaults(run=tasks.run_collect, command_name="farm collect")


def run_local(args):
    return local.run_bundle(args.bundle, job_params=local.parse_job_params(args.job_param),
                            retry_failed=args.retry_failed)


def output_folder(args):
    """(template default of OutputDir, parameter values, the folder on this machine)."""
    bundle = Path(args.bundle).resolve()
    if not args.out_dir:
        return jb.DEFAULT_OUTPUT, {}, bundle / jb.DEFAULT_OUTPUT
    folder = Path(args.out_dir).resolve()
    if folder == bundle or bundle in folder.parents:  # inside: relative, so the bundle can move
        return folder.relative_to(bundle).as_posix(), {}, folder
    return jb.DEFAULT_OUTPUT, {"OutputDir": str(folder)}, folder


def check_outputs(folder, names, overwrite):
    """Refuse to write a job that would replace files the user has, unless ``--overwrite``."""
    existing = [name for name in names if (folder / name).exists()]
    if existing and not overwrite:
        raise ValueError(f"--out-dir={str(folder)!r}: {', '.join(existing)} exist(s); pass --overwrite to let the "
                         "job replace them")


def input_copies(paths, folder, param, suffixes):
    """(source, path in the bundle) for input files, each checked; names must be distinct."""
    copies, stems = [], {}
    for path in map(Path, paths):
        if not path.is_file():
            raise ValueError(f"{param}={str(path)!r}: no such file")
        if path.suffix.lower() not in suffixes:
            raise ValueError(f"{param}={str(path)!r}: the file name must end in one of {', '.join(suffixes)}")
        jb.check_file_name(path.name, param)
        if path.stem in stems:
            raise ValueError(f"{param}={str(path)!r}: has the same name as {stems[path.stem]}; outputs would collide")
        stems[path.stem] = str(path)
        copies.append((path, f"{folder}/{path.name}"))
    return copies


def finish(args, job_template, copies, values):
    """Validate, write the bundle, and run it when asked."""
    jb.existing_template(args.bundle, args.overwrite, copies)
    jb.validate(job_template, Path(args.bundle).resolve(), values)
    path = jb.write_bundle(args.bundle, job_template, copies, values)
    steps = ", ".join(f"{s['name']} ({task_count(s)} tasks)" for s in job_template["steps"])
    print(f"wrote {path}: {steps}")
    if args.run_local:
        return local.run_bundle(args.bundle)
    return 0


def task_count(step):
    definitions = step.get("parameterSpace", {}).get("taskParameterDefinitions", [])
    if not definitions:
        return 1
    first = definitions[0]["range"]
    if isinstance(first, str):  # an INT range expression "0-N"
        low, high = first.split("-")
        return int(high) - int(low) + 1
    return len(first)


def write_render(args, render_actions):
    copies = input_copies(args.scenes, SCENES, "SCENE", (".py", ".blend"))
    default_out, values, folder = output_folder(args)
    outputs = [f"{Path(source).stem}.{args.format}" for source, _ in copies]
    check_outputs(folder, outputs + [tasks.OUTPUT_LIST], args.overwrite)
    options = option_argv(render_actions, args)
    scene = "{{Param.BundleDir}}/" + SCENES + "/{{Task.Param.Scene}}"
    render_step = jb.step(
        "Render", jb.bumpkit_action("render", scene, "--out-dir", "{{Param.OutputDir}}", "--format", args.format,
                                    *options, "--jobs", "1", "--timeout", "{{Param.Timeout}}",
                                    "--blender={{Param.Blender}}"),
        task_parameters=[{"name": "Scene", "type": "STRING", "range": [Path(s).name for s, _ in copies]}])
    list_step = jb.step("List", jb.bumpkit_action("farm", "collect", "--out-dir", "{{Param.OutputDir}}", *outputs),
                        depends_on="Render")
    parameters = jb.job_parameters(python=args.python, timeout=args.timeout, output=default_out, blender=args.blender)
    name = args.name or f"Bumpkit render of {len(copies)} scene{'s' * (len(copies) != 1)}"
    return finish(args, jb.template(name, parameters, [render_step, list_step]), copies, values)


def write_normals(args, normal_actions):
    from .. import normals_command

    normals_command.check_options(args)
    copies = input_copies(args.heights, INPUTS, "HEIGHT", (".exr", ".png", ".tif", ".tiff"))
    default_out, values, folder = output_folder(args)
    outputs = [f"{Path(source).stem}_normals.exr" for source, _ in copies]
    check_outputs(folder, outputs + [tasks.OUTPUT_LIST], args.overwrite)
    height = "{{Param.BundleDir}}/" + INPUTS + "/{{Task.Param.Height}}"
    bake_step = jb.step(
        "Normals", jb.bumpkit_action(*jb.timed("bake-normals", height, "--out",
                                               "{{Param.OutputDir}}/{{Task.Param.Normals}}",
                                               *option_argv(normal_actions, args), "--overwrite")),
        task_parameters=[{"name": "Height", "type": "STRING", "range": [Path(s).name for s, _ in copies]},
                         {"name": "Normals", "type": "STRING", "range": outputs}],
        combination="(Height, Normals)")
    list_step = jb.step("List", jb.bumpkit_action("farm", "collect", "--out-dir", "{{Param.OutputDir}}", *outputs),
                        depends_on="Normals")
    parameters = jb.job_parameters(python=args.python, timeout=args.timeout, output=default_out)
    name = args.name or f"Bumpkit normal maps of {len(copies)} height image{'s' * (len(copies) != 1)}"
    return finish(args, jb.template(name, parameters, [bake_step, list_step]), copies, values)


def write_patchmap(args, patchmap_actions):
    from .. import patchmap_command
    from ..core import patchmap as pm
    from ..pipelines.patchmap import level_path

    jb.check_file_name(args.out, "--out")
    if args.normals:
        jb.check_file_name(args.normals, "--normals")
    with tempfile.TemporaryDirectory() as scratch:  # every bake parameter checked as bake-patchmap does
        layout = patchmap_command.plan_from_args(
            args, out=Path(scratch) / args.out, normals=args.normals and Path(scratch) / args.normals).layout
    parts = args.parts or pm.parts_for(layout, PART_TEXELS)
    pm.split(layout, parts)
    default_out, values, folder = output_folder(args)
    outputs = [args.out, *(level_path(args.out, n).name for n in layout.levels if n != layout.size)]
    outputs += [args.normals] if args.normals else []
    check_outputs(folder, outputs, args.overwrite)
    options = option_argv(patchmap_actions, args)
    parts_dir = "{{Param.OutputDir}}/" + Path(args.out).stem + ".parts"
    split = ["--parts", parts, "--parts-dir", parts_dir]
    bake_step = jb.step("Bake", jb.bumpkit_action(*jb.timed("farm", "patchmap-part", "--part", "{{Task.Param.Part}}",
                                                            *split, *options)),
                        task_parameters=[{"name": "Part", "type": "INT", "range": f"0-{parts - 1}"}])
    merged = ["--out", "{{Param.OutputDir}}/" + args.out]
    merged += ["--normals", "{{Param.OutputDir}}/" + args.normals] if args.normals else []
    merge_step = jb.step("Merge", jb.bumpkit_action(*jb.timed("farm", "patchmap-merge", *split, *merged, *options)),
                         depends_on="Bake")
    parameters = jb.job_parameters(python=args.python, timeout=args.timeout, output=default_out)
    name = args.name or (f"Bumpkit patchmap {layout.columns}x{layout.rows} of {layout.size}² in {parts} "
                         f"part{'s' * (parts != 1)}")
    return finish(args, jb.template(name, parameters, [bake_step, merge_step]), [], values)

