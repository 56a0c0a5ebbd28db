# SPDX-License-Identifier: GPL-3.0-or-later
"""A job bundle run on this machine, task by task, through ``openjd run`` (openjd-cli).

``openjd run`` ends its session at the first failing task, so each task runs in a session of its
own: a failing task fails alone and the others still run, as on a farm. A step whose
dependencies have failed tasks is not run. Every task's log goes to ``logs/`` in the bundle and
its state to ``logs/status.json``, so ``--retry-failed`` reruns only what failed.
"""

import importlib.util
import json
import re
import subprocess
import sys
import time
from pathlib import Path

from ..files import atomic_output
from .bundle import TEMPLATE_NAME, openjd_model, read_values

LOGS = "logs"
STATUS = "status.json"
_TIMESTAMP = re.compile(r"^\d+:\d\d:\d\d(\.\d+)?\s")
_ERROR = re.compile(r"(^|\s)error: ")


def openjd_command():
    if importlib.util.find_spec("openjd.cli") is None:
        raise ValueError("--run-local: needs the openjd-cli package (pip install openjd-cli==0.8.0)")
    return [sys.executable, "-m", "openjd"]


def parse_job_params(items):
    values = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--job-param={item!r}: must be NAME=VALUE, e.g. Timeout=60")
        values[name] = value
    return values


def job_steps(bundle, values):
    """[(step name, [names of the steps it depends on], [task parameter dicts])] in template order."""
    import yaml

    model = openjd_model()
    document = yaml.safe_load((Path(bundle) / TEMPLATE_NAME).read_text(encoding="utf-8"))
    try:
        decoded = model.decode_job_template(template=document)
        resolved = model.preprocess_job_parameters(job_template=decoded, job_parameter_values=values,
                                                   job_template_dir=Path(bundle), current_working_dir=Path(bundle))
        job = model.create_job(job_template=decoded, job_parameter_values=resolved)
    except (model.DecodeValidationError, ValueError) as error:
        raise ValueError(f"job bundle {str(bundle)!r}: {str(error).splitlines()[-1].strip()}") from None
    steps = []
    for step in job.steps:
        if step.parameterSpace is None:
            tasks = [{}]
        else:
            tasks = [{name: str(value.value) for name, value in task.items()}
                     for task in model.StepParameterSpaceIterator(space=step.parameterSpace)]
        depends = [d.dependsOn for d in (step.dependencies or ())]
        steps.append((step.name, depends, tasks))
    return steps


def task_key(task):
    return ",".join(f"{name}={value}" for name, value in task.items()) or "(one task)"


def error_line(log_text):
    """The last one-line error of Bumpkit in an ``openjd run`` log (timestamps removed)."""
    lines = [_TIMESTAMP.sub("", line).strip() for line in log_text.splitlines()]
    errors = [line for line in lines if _ERROR.search(line) and "Open Job Description CLI" not in line]
    if errors:
        return errors[-1]
    status = [line for line in lines if line.startswith("Process pid") and "exited with code" in line]
    return status[-1] if status else "failed (see the log)"


def run_bundle(bundle, *, job_params=None, retry_failed=False, out=None, err=None):
    """Run every task of the bundle (or, with ``retry_failed``, those not done); exit status 0 or 1."""
    out, err = out or sys.stdout, err or sys.stderr
    bundle = Path(bundle).resolve()
    if not (bundle / TEMPLATE_NAME).is_file():
        raise ValueError(f"BUNDLE={str(bundle)!r}: no {TEMPLATE_NAME} there; not a job bundle")
    openjd = openjd_command()
    values = {"Python": sys.executable, **read_values(bundle), **(job_params or {})}
    steps = job_steps(bundle, values)
    logs = bundle / LOGS
    logs.mkdir(exist_ok=True)
    status_path = logs / STATUS
    status = json.loads(status_path.read_text()) if retry_failed and status_path.is_file() else {}
    failed_steps = set()
    for name, depends, tasks in steps:
        done = status.setdefault(name, {})
        blocked = [d for d in depends if d in failed_steps]
        if blocked:
            failed_steps.add(name)
            print(f"{name}: not run, step {', '.join(blocked)} has failed tasks", file=err)
            continue
        for task in tasks:
            key = task_key(task)
            if retry_failed and done.get(key) == "done":
                continue
            log_path = logs / (re.sub(r"[^\w.=-]+", "_", f"{name}-{key}") + ".log")
            command = [*openjd, "run", str(bundle / TEMPLATE_NAME), "--step", name, "--no-run-dependencies"]
            for parameter, value in task.items():
                command += ["--task-param", f"{parameter}={value}"]
            for parameter, value in values.items():
                command += ["--job-param", f"{parameter}={value}"]
            start = time.perf_counter()
            with open(log_path, "w", encoding="utf-8") as log:
                returncode = subprocess.run(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                            cwd=bundle).returncode
            seconds = time.perf_counter() - start
            if returncode == 0:
                done[key] = "done"
                print(f"{name} {key}: done in {seconds:.1f} s", file=out, flush=True)
            else:
                done[key] = "failed"
                failed_steps.add(name)
                line = error_line(log_path.read_text(encoding="utf-8", errors="replace"))
                print(f"{name} {key}: failed: {line} (log: {log_path.relative_to(bundle)})", file=err, flush=True)
            with atomic_output(status_path) as tmp:
                tmp.write_text(json.dumps(status, indent=1), encoding="utf-8")
    if failed_steps:
        print(f"job not complete; after fixing the cause, rerun the failed tasks with "
              f"python -m bumpkit farm run-local {bundle} --retry-failed", file=err)
        return 1
    return 0
