# SPDX-License-Identifier: GPL-3.0-or-later
"""conftest keeps the markers honest: a numpy test that touches Blender's data fails, and so does
a test that renders without the render marker, in this process or in a child process."""

import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest import TESTS

pytestmark = [pytest.mark.render, pytest.mark.slow]  # renders in a test run of its own

SAMPLE = '''
import subprocess
import sys

import bpy
import pytest

from bumpkit import render

CHILD_RENDER = "from bumpkit import render; render.uv_plane(); render.camera_ortho(); render.render(resolution=(8, 8))"


def tiny_scene():
    render.uv_plane()
    render.camera_ortho()


@pytest.mark.numpy
def test_numpy_but_touches_data():
    assert len(bpy.data.objects) == 0


def test_renders_in_a_child_unmarked():
    subprocess.run([sys.executable, "-c", CHILD_RENDER], check=True, capture_output=True)


def test_renders_through_a_name_the_scan_cannot_follow_unmarked():
    tiny_scene()
    start = render.render
    start(resolution=(8, 8))


@pytest.mark.render
def test_renders_through_the_same_name_marked():
    tiny_scene()
    start = render.render
    start(resolution=(8, 8))


def test_renders_where_the_scan_sees_it():
    tiny_scene()
    render.render(resolution=(8, 8))
'''


def test_unmarked_renders_and_numpy_tests_that_touch_blender_fail(tmp_path):
    for name in ("conftest.py", "pytest.ini", "imagetest.py"):
        shutil.copy2(TESTS / name, tmp_path / name)
    shutil.copytree(TESTS / "render_probe", tmp_path / "render_probe", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "test_sample.py").write_text(SAMPLE)
    command = [sys.executable, "-m", "pytest", "test_sample.py", "-p", "no:cacheprovider", "-rA"]
    # pytest prints summary lines whole (so each message twice) where CI or BUILD_NUMBER is set
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "BUILD_NUMBER")}
    run = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)
    outcomes = {}  # a test can pass its call and then fail in teardown, where the render check is
    for outcome, test in re.findall(r"^(PASSED|FAILED|ERROR) test_sample.py::(\w+)", run.stdout, re.M):
        outcomes.setdefault(test, set()).add(outcome)
    failed = {test for test, seen in outcomes.items() if seen & {"FAILED", "ERROR"}}
    assert failed == {"test_numpy_but_touches_data", "test_renders_in_a_child_unmarked",
                      "test_renders_through_a_name_the_scan_cannot_follow_unmarked"}, run.stdout[-4000:]
    assert len(outcomes) == 5, run.stdout[-4000:] + run.stderr[-2000:]
    assert "marked numpy but used bpy.data.objects" in run.stdout
    assert run.stdout.count("it rendered 1 time(s): mark it render") == 2
    fast = subprocess.run([*command, "--collect-only", "-q", "-m", "not render"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert "3/5 tests collected (2 deselected)" in fast.stdout, fast.stdout[-2000:]
