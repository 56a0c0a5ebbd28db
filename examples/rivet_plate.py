# SPDX-License-Identifier: GPL-3.0-or-later
"""Rivet plate: the "rivets" raytraced BumpPattern (spheres per cell, thesis §4.6) with shadows.

    python -m bumpkit render examples/rivet_plate.py --out out/rivet_plate.png
"""


def build(scene):
    import bumpkit
    from bumpkit import render
    from bumpkit.addon import generators

    bumpkit.register()  # the generators keep their settings on the material
    plate = render.uv_plane(size=2.0, name="Plate")
    sun = render.sun((0.5, 0.35, -0.6), strength=4.0)
    generators.apply([plate], "raytraced_pattern", {"Pattern": "rivets", "Tiling": 1.0, "Shadows": True}, light=sun)
    render.camera_perspective(view_deg=50.0, azimuth_deg=-100.0, distance=3.0, fov_deg=40.0)
    render.world_color((0.12, 0.13, 0.15))
    scene.render.resolution_x = scene.render.resolution_y = 256
    scene.cycles.samples = 16


if __name__ == "__main__":
    from bumpkit import render

    render.scene_main(build)
