# SPDX-License-Identifier: GPL-3.0-or-later
"""Parallax occlusion mapping of a relief (a dome, a hard-edged block, a ramp), self-shadowed,
next to the same plane roughened by a heightmap made only of DiamondSquare patches.

    python -m bumpkit render examples/parallax_relief.py --out out/parallax_relief.png
"""


def build(scene):
    import bumpkit
    from bumpkit import render
    from bumpkit.addon import generators

    bumpkit.register()
    sun = render.sun((0.5, 0.6, -0.5), strength=3.0)
    relief = render.uv_plane(size=1.4, name="Relief", location=(-0.75, 0.0, 0.0))
    generators.apply([relief], "parallax", {"Demo Tiles": 1, "Depth": 0.08, "Max Steps": 48, "Refinement": "secant",
                                            "Shadows": True}, light=sun)
    rough = render.uv_plane(size=1.4, name="Patches", location=(0.75, 0.0, 0.0))
    generators.apply([rough], "roughened", {"Depth": 0.06, "Max Steps": 32, "Patch Size": "17", "Cells": 4.0,
                                            "Intensity": 0.3, "Shadows": True}, light=sun)
    render.camera_perspective(view_deg=50.0, azimuth_deg=-90.0, distance=3.4, fov_deg=45.0)
    render.world_color((0.15, 0.16, 0.18))
    scene.render.resolution_x, scene.render.resolution_y = 384, 192
    scene.cycles.samples = 16


if __name__ == "__main__":
    from bumpkit import render

    render.scene_main(build)
