# SPDX-License-Identifier: GPL-3.0-or-later
"""Job templates (``jobtemplate-2023-09``) and the bundle folder that holds one.

Facts of the specification used here (Open Job Description, 2023-09 template schemas):
``{{Param.Name}}`` and ``{{Task.Param.Name}}`` are format strings in ``args``; a PATH job
parameter's default must be relative and is joined to the template's folder (AWS Deadline
Cloud resolves it against the bundle folder the same way); an action's ``timeout`` may only be
a format string with the FEATURE_BUNDLE_1 extension, so the timeout is passed to Bumpkit's
own commands instead and the template needs no extension.
"""

import filecmp
import shutil
from pathlib import Path

from ..files import atomic_output

SPECIFICATION = "jobtemplate-2023-09"
TEMPLATE_NAME = "template.yaml"
VALUES_NAME = "parameter_values.yaml"
DEFAULT_OUTPUT = "output"  # the output folder inside the bundle, unless --out-dir names another
BUMPKIT = ["-m", "bumpkit"]  # how a task starts Bumpkit: {{Param.Python}} -m bumpkit …


def openjd_model():
    """The ``openjd.model`` module, or one line saying how to install it."""
    try:
        import openjd.model
    except ImportError:
        raise ValueError("writing a job bundle needs the openjd-model package "
                         "(pip install openjd-model==0.13.0); it is not part of the Blender extension") from None
    return openjd.model


def check_file_name(name, param):
    """A file name that can stand in a template: no format-string braces, no folders."""
    if "{{" in name or "}}" in name:
        raise ValueError(f"{param}={name!r}: the name may not contain '{{{{' or '}}}}' (OpenJD format strings)")
    if Path(name).name != name or name in ("", ".", ".."):
        raise ValueError(f"{param}={name!r}: must be a file name without folders")
    return name


def job_parameters(*, python, timeout, output=DEFAULT_OUTPUT, blender=None):
    """The job parameters every Bumpkit job has; ``output`` is OutputDir's default (relative to the
    bundle); ``blender`` (a string, may be empty) adds the parameter Blender."""
    parameters = [
        {"name": "Python", "type": "STRING", "minLength": 1, "default": python,
         "description": "A Python 3.11+ with the bumpkit package and, unless Blender is set, the bpy module"},
    ]
    if blender is not None:
        parameters.append({"name": "Blender", "type": "STRING", "default": blender,
                           "description": "A Blender 4.2+ binary to render with; empty: the bpy module of Python"})
    parameters += [
        {"name": "BundleDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "IN", "default": ".",
         "description": "This job bundle (its scenes and inputs)"},
        {"name": "OutputDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "OUT",
         "default": output, "description": "Where the renders and bakes are written"},
        {"name": "Timeout", "type": "INT", "minValue": 1, "default": int(timeout),
         "description": "Seconds one task may run before it is stopped and fails"},
    ]
    return parameters


def bumpkit_action(*args):
    """An ``onRun`` action running ``python -m bumpkit ARGS``."""
    return {"actions": {"onRun": {"command": "{{Param.Python}}", "args": [*BUMPKIT, *map(str, args)]}}}


def timed(*args):
    """``bumpkit ARGS`` under ``farm exec``: in an existing output folder, stopped after the job's
    Timeout with a one-line error."""
    return ("farm", "exec", "--timeout", "{{Param.Timeout}}", "--make-dir", "{{Param.OutputDir}}", "--", *args)


def step(name, script, task_parameters=None, combination=None, depends_on=None):
    result = {"name": name}
    if task_parameters:
        space = {"taskParameterDefinitions": task_parameters}
        if combination:
            space["combination"] = combination
        result["parameterSpace"] = space
    if depends_on:
        result["dependencies"] = [{"dependsOn": depends_on}]
    result["script"] = script
    return result


def template(name, parameters, steps):
    return {"specificationVersion": SPECIFICATION, "name": name, "parameterDefinitions": parameters,
            "steps": steps}


def validate(job_template, bundle, values):
    """Check the template and its parameter values with ``openjd-model`` (as a farm would)."""
    model = openjd_model()
    try:
        decoded = model.decode_job_template(template=job_template)
        resolved = model.preprocess_job_parameters(
            job_template=decoded, job_parameter_values={k: str(v) for k, v in values.items()},
            job_template_dir=Path(bundle), current_working_dir=Path(bundle))
        model.create_job(job_template=decoded, job_parameter_values=resolved)
    except (model.DecodeValidationError, ValueError) as error:
        lines = [line.strip() for line in str(error).splitlines() if line.strip()]
        raise ValueError(f"job template: {' '.join(lines[-2:])}") from None


def existing_template(bundle, overwrite, copies=()):
    """Refuse a folder that already holds a job bundle, or a file that one of ``copies`` ((source,
    path in the bundle) pairs) would replace by other content, unless ``overwrite``."""
    path = Path(bundle) / TEMPLATE_NAME
    if path.exists() and not overwrite:
        raise ValueError(f"--bundle={str(bundle)!r}: already holds {TEMPLATE_NAME}; pass --overwrite to replace it")
    for source, relative in copies if not overwrite else ():
        target = Path(bundle) / relative
        if target.exists() and not filecmp.cmp(source, target, shallow=False):
            raise ValueError(f"--bundle={str(bundle)!r}: {relative} exists with other content; "
                             "pass --overwrite to replace it")
    parent = Path(bundle).resolve().parent
    if not parent.is_dir():
        raise ValueError(f"--bundle={str(bundle)!r}: the folder {str(parent)!r} does not exist")


def write_bundle(bundle, job_template, copies=(), values=None):
    """Write the bundle folder: ``copies`` ((source, path in the bundle) pairs), the parameter
    values (a dict, written as ``parameter_values.yaml`` when not empty), and the template last,
    so that a folder with a template is a complete bundle. Every file is written atomically."""
    import yaml  # PyYAML comes with openjd-model

    bundle = Path(bundle)
    bundle.mkdir(exist_ok=True)
    for source, relative in copies:
        target = bundle / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(target) as tmp:
            shutil.copyfile(source, tmp)
    values_path = bundle / VALUES_NAME
    if values:
        listed = {"parameterValues": [{"name": k, "value": v} for k, v in values.items()]}
        with atomic_output(values_path) as tmp:
            tmp.write_text(yaml.safe_dump(listed, sort_keys=False), encoding="utf-8")
    elif values_path.exists():
        values_path.unlink()  # a rewritten bundle without values must not keep old ones
    with atomic_output(bundle / TEMPLATE_NAME) as tmp:
        tmp.write_text(yaml.safe_dump(job_template, sort_keys=False, allow_unicode=True), encoding="utf-8")
    return bundle / TEMPLATE_NAME


def read_values(bundle):
    """The parameter values stored in a bundle (``{}`` when it has none)."""
    import yaml

    path = Path(bundle) / VALUES_NAME
    if not path.is_file():
        return {}
    listed = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    return {item["name"]: item["value"] for item in listed.get("parameterValues", [])}
