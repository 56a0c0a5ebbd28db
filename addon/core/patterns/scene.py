# SPDX-License-Identifier: GPL-3.0-or-later
"""Camera rays of the test scenes (the render driver's conventions, without bpy)."""

import math

import numpy as np

def view_vector(view_deg, azimuth_deg=0.0):
    """Unit vector (3,) from the surface towards the camera (view angle from +Z, azimuth from +X)."""
    theta, phi = math.radians(view_deg), math.radians(azimuth_deg)
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])


def ortho_plane_uv(width, height, *, scale, plane_size, view_deg=0.0, azimuth_deg=0.0):
    """UV (H, W, 2) where the pixel-centre rays of an orthographic camera meet a plane.

    The plane of ``plane_size`` scene units lies at z = 0 centred on the origin, UV 0..1 over
    it; the camera (``render.camera_ortho``) looks at the origin, its wider image side spanning
    ``scale`` units. Row 0 is the top of the image.
    """
    back = view_vector(view_deg, azimuth_deg)
    if math.sin(math.radians(view_deg)) < 1e-12:
        right, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    else:
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
    pixel = scale / max(width, height)
    x = (np.arange(width) + 0.5 - width / 2) * pixel
    y = (height / 2 - np.arange(height) - 0.5) * pixel
    start = x[None, :, None] * right + y[:, None, None] * up  # points on the image plane through 0
    t = -start[..., 2] / (-back[2])
    hit = start - t[..., None] * back
    return hit[..., :2] / plane_size + 0.5
