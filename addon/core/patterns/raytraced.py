# SPDX-License-Identifier: GPL-3.0-or-later
"""Raytraced BumpPatterns: bodies below the surface, traced per cell, with shadow rays."""

import numpy as np

from .. import intersect
from .spec import MIN_VIEW_Z, SHADOW_BIAS, blank_outputs, euler_matrix

def intersect_body(body, origin, direction, t_min=0.0):
    """First hit (t, normal) of a validated body; ``origin`` in cell coordinates (N, 3).

    The ray is moved into the body's frame (position, then the inverse rotation); the normal
    is rotated back. A ray starting inside a convex body hits at ``t_min`` with the surface's
    normal +Z (the body is cut by the surface plane).
    """
    matrix = euler_matrix(body["rotation"])
    o = (origin - np.asarray(body["position"])) @ matrix  # row vectors: o · R = Rᵀ o
    d = direction @ matrix
    kind = body["type"]
    if kind == "rounded_box":
        t, n = intersect.rounded_box(o, d, np.asarray(body["size"]) / 2, body["radius"], t_min)
        return t, n @ matrix.T
    if kind == "torus":
        t, n = intersect.torus(o, d, body["major_radius"], body["minor_radius"], t_min)
        return t, n @ matrix.T
    if kind == "sphere":
        t_in, t_out, n = intersect.sphere(o, d, body["radius"])
    elif kind == "cylinder":
        t_in, t_out, n = intersect.cylinder(o, d, body["radius"], body["height"] / 2)
    elif kind == "cone":
        t_in, t_out, n = intersect.capped_cone(o, d, body["radius_bottom"], body["radius_top"], body["height"] / 2)
    else:
        t_in, t_out, n = intersect.box(o, d, np.asarray(body["size"]) / 2)
    return intersect.first_hit(t_in, t_out, n @ matrix.T, t_min)


def _nearest(pattern, origin, direction, t_min=0.0):
    """Nearest body hit over the (2·reach+1)² cells around each ray: (t, normal, index+1)."""
    n = len(origin)
    cell = np.floor(origin[:, :2])
    local = origin - np.concatenate([cell, np.zeros((n, 1))], 1)
    best_t = np.full(n, np.inf)
    best_n = np.tile([0.0, 0.0, 1.0], (n, 1))
    best_id = np.zeros(n)
    reach = pattern["reach"]
    for dj in range(-reach, reach + 1):
        for di in range(-reach, reach + 1):
            shifted = local - np.array([di, dj, 0.0])
            for index, body in enumerate(pattern["bodies"]):
                t, normal = intersect_body(body, shifted, direction, t_min)
                closer = t < best_t
                best_t = np.where(closer, t, best_t)
                best_n = np.where(closer[:, None], normal, best_n)
                best_id = np.where(closer, index + 1, best_id)
    return best_t, best_n, best_id


def _unit(v, n):
    v = np.broadcast_to(np.asarray(v, np.float64), (n, 3))
    length = np.linalg.norm(v, axis=1, keepdims=True)
    if (length == 0.0).any():
        raise ValueError("view/light vector of length 0: must be non-zero")
    return v / length


def evaluate_raytraced(pattern, uv, view, light=None):
    """Outputs of a validated raytraced pattern at ``uv`` (N, 2) seen along ``view``.

    ``view`` (3,) or (N, 3): tangent-space vector towards the eye; its z is clamped to
    ≥ ``MIN_VIEW_Z``. ``light`` (3,) or (N, 3): towards the light; ``None`` = no shadow test
    (shadow = 1 everywhere). See the module docstring for the outputs.
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    n = len(uv)
    view = _unit(view, n).copy()
    view[:, 2] = np.maximum(view[:, 2], MIN_VIEW_Z)
    direction = -view
    origin = np.concatenate([uv * np.asarray(pattern["tiles"]), np.zeros((n, 1))], 1)
    t, normal, ids = _nearest(pattern, origin, direction)
    base_t = pattern["depth"] / view[:, 2]
    miss = ~(t < base_t)
    out = blank_outputs(n, pattern["base"])
    t = np.where(miss, base_t, t)
    normal[miss] = (0.0, 0.0, 1.0)
    ids[miss] = 0.0
    point = origin + t[:, None] * direction
    out["normal"], out["id"], out["depth"] = normal, ids, -point[:, 2]
    for index, body in enumerate(pattern["bodies"]):
        mask = ids == index + 1
        out["color"][mask] = body["color"]
        out["roughness"][mask] = body["roughness"]
        out["metallic"][mask] = body["metallic"]
    if light is not None:
        out["shadow"] = shadow(pattern, point, normal, _unit(light, n))
    if pattern["silhouette"]:
        for key in ("color", "roughness", "metallic", "depth", "shadow"):
            out[key][miss] = 0.0
        out["alpha"][miss] = 0.0
        out["normal"][miss] = (0.0, 0.0, 1.0)
    return out


def shadow(pattern, point, normal, light):
    """1 where the point (N, 3, cell coordinates) sees the light (N, 3), else 0.

    0 where the light is below the surface's horizon or behind the hit's own normal; else a
    shadow ray from ``point + SHADOW_BIAS·normal`` towards the light against all bodies.
    """
    facing = (np.einsum("ij,ij->i", normal, light) > 0.0) & (light[:, 2] > 0.0)
    start = point + SHADOW_BIAS * normal
    t, _, _ = _nearest(pattern, start, light, t_min=0.0)
    return (facing & ~np.isfinite(t)).astype(np.float64)
