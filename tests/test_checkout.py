# SPDX-License-Identifier: GPL-3.0-or-later
"""The suite runs from a checkout in any folder, also one whose name is not a Python identifier
("bumpkit-main", what a downloaded archive unpacks to). `.ci/run` runs the whole suite so."""

import shutil
import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


@pytest.mark.slow  # a test run in a child process
def test_the_suite_runs_from_a_folder_named_bumpkit_main(tmp_path):
    checkout = tmp_path / "bumpkit-main"
    checkout.mkdir()
    for name in ("__init__.py", "pyproject.toml"):  # the root __init__.py is what pytest must not import
        shutil.copy2(ROOT / name, checkout / name)
    shutil.copytree(ROOT / "tests", checkout / "tests",
                    ignore=shutil.ignore_patterns("__pycache__", ".pytest_cache", "failures"))
    # a short file that uses Blender (the reset to an empty file runs there too), without its renders
    run = subprocess.run([sys.executable, "-m", "pytest", "tests/test_graph.py", "-m", "not render", "-q",
                          "-p", "no:cacheprovider"],
                         cwd=checkout, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "passed" in run.stdout
