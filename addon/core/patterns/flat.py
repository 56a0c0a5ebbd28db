# SPDX-License-Identifier: GPL-3.0-or-later
"""2D BumpPatterns: ornaments of implicit shapes with analytic normals (Listing 12)."""

import numpy as np

from .spec import blank_outputs

def _assign(out, mask, ornament_id, material, normal):
    out["color"][mask] = material["color"]
    out["roughness"][mask] = material["roughness"]
    out["metallic"][mask] = material["metallic"]
    out["normal"][mask] = normal[mask]
    out["id"][mask] = ornament_id


def hole_grid(uv, ornament):
    """(hit, inner, normal) of a hole grid at ``uv`` (N, 2): a cone into the material.

    In hole-cell units q = fract((uv − offset)·count) − ½, r = |q|: inside ``outer_radius``
    the wall's normal is normalize(−slope·q/r, 1); inside ``inner_radius`` a flat disc.
    """
    q = (uv - np.asarray(ornament["offset"])) * np.asarray(ornament["count"])
    q = q - np.floor(q) - 0.5
    r = np.hypot(q[:, 0], q[:, 1])
    hit = r < ornament["outer_radius"]
    inner = r < ornament["inner_radius"]
    direction = q / np.where(r > 0.0, r, 1.0)[:, None]
    normal = np.concatenate([-ornament["slope"] * direction, np.ones((len(uv), 1))], 1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal[inner] = (0.0, 0.0, 1.0)
    return hit, inner, normal


def sine_stripe(uv, ornament, time=0.0):
    """(hit, normal) of a sine stripe at ``uv`` (N, 2), ``time`` in seconds.

    dst = v − centre(u); inside |dst| < width/2 the normal tilts across the curve by
    asin(height · dst / (width/2)).
    """
    phase = 2.0 * np.pi * (ornament["frequency"] * uv[:, 0] + ornament["speed"] * time)
    centre = ornament["offset"] + ornament["amplitude"] * np.sin(phase)
    slope = ornament["amplitude"] * 2.0 * np.pi * ornament["frequency"] * np.cos(phase)
    dst = uv[:, 1] - centre
    half = ornament["width"] / 2.0
    hit = np.abs(dst) < half
    tilt = ornament["height"] * np.clip(dst / half, -1.0, 1.0)
    grad = np.stack([-slope, np.ones_like(slope)], 1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    normal = np.concatenate([tilt[:, None] * grad, np.sqrt(np.maximum(1.0 - tilt * tilt, 0.0))[:, None]], 1)
    return hit, normal


def evaluate_2d(pattern, uv, time=0.0):
    """Outputs of a validated 2D pattern at ``uv`` (N, 2); see the module docstring."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    out = blank_outputs(len(uv), pattern["base"])
    order = sorted(range(len(pattern["ornaments"])), key=lambda i: pattern["ornaments"][i]["z"])
    for index in order:
        ornament = pattern["ornaments"][index]
        if ornament["type"] == "hole_grid":
            hit, inner, normal = hole_grid(uv, ornament)
            _assign(out, hit, index + 1, ornament, normal)
            out["color"][inner] = ornament["inner_color"]
        else:
            hit, normal = sine_stripe(uv, ornament, time)
            _assign(out, hit, index + 1, ornament, normal)
    return out
