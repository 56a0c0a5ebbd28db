# SPDX-License-Identifier: GPL-3.0-or-later
"""A riveted panel: the Raytraced pattern generator's rivets (spheres traced per cell, thesis
§4.6) with self-shadows on a steel plate leaning against a wall, in Blender's city light.

    python -m bumpkit render examples/gallery/rivet_panel.py --out out/rivet_panel.png
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def build(scene):
    import bumpkit
    import stage
    from bumpkit import render
    from bumpkit.addon import generators

    bumpkit.register()
    panel = render.uv_grid(1, 1, size=(3.0, 1.6), name="Panel", location=(0.0, 0.0, 0.8))
    stage.scale_uv(panel, 3.0 / 1.6 * 1.5, 1.5)  # square cells, 1.5 tiles up the panel
    panel.rotation_euler = (math.radians(80.0), 0.0, 0.0)
    sun = render.sun((0.45, 0.7, -0.55), strength=4.0, angle_deg=1.0)
    generators.apply([panel], "raytraced_pattern", {"Pattern": "rivets", "Tiling": 1.0, "Shadows": True}, light=sun)
    stage.ground()
    render.camera_perspective(view_deg=75.0, azimuth_deg=-110.0, distance=4.8, fov_deg=50.0, target=(0.1, 0, 0.8))
    stage.finish(scene, "city", strength=1.0)


if __name__ == "__main__":
    from bumpkit import render

    render.scene_main(build)
