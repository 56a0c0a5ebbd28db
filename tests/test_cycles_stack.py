# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar's heaviest tracers fit Cycles' SVM stack: a shader that needs more than its 255
slots compiles empty, renders black and prints "out of SVM stack space". Before 5.2 they fit
because the node groups read Separate XYZ components as dot products
(``compat.separate_xyz_holds_unread_outputs``)."""

import pytest

from bumpkit import render
from bumpkit.addon import generators as gen
from bumpkit.addon.bench.cost import BRICK_HEAVY

HEAVIEST = {
    "brick wall, step tracer": ("brick_wall", BRICK_HEAVY),  # 4.2: 131 slots, 255+ with Separate XYZ
    # 23 cell steps; the chain with self-shadow (4.2: 201 slots, 255+ with Separate XYZ)
    "brick wall, exact tracer": ("brick_wall", {"Tracing": "EXACT", "Depth": 0.03, "Shadow Steps": 4}),
    "parallax": ("parallax", {"Max Steps": 128, "Refinement": "secant", "Shadows": True}),  # 4.2: 100 slots
}


@pytest.mark.parametrize("case", HEAVIEST)
def test_the_heaviest_tracers_compile_and_render_lit(addon, capfd, case):
    key, values = HEAVIEST[case]
    plane = render.uv_plane(size=2.0)
    render.camera_perspective(50.0, azimuth_deg=30.0, distance=2.5, fov_deg=40.0)
    light = render.sun((0.3, -0.4, -1.0), strength=3.0)
    material, problems = gen.apply([plane], key, values, backend="NODES", light=light)
    assert problems == []
    capfd.readouterr()
    image = render.render(resolution=(8, 8)).combined
    printed = "".join(capfd.readouterr())
    assert "out of SVM stack space" not in printed
    assert image[..., :3].max() > 0.05
