# SPDX-License-Identifier: GPL-3.0-or-later
"""Normals from a height field: the thesis' 2-, 4- and 8-neighbour cross-product schemes
(§4.3, Formula 4.1 "Normale = Tangente × Binormale", Listing 6), central differences and Sobel.

numpy reference, no ``bpy``. Everything is computed in float32, as the shaders do.

Conventions
-----------
- Tangent space: +X is the image's right (U), +Y its up (V, towards row 0 of an image array),
  +Z points out of the surface. A flat field gives (0, 0, 1).
- The surface is ``z = strength · h(x, y)``: a neighbour at integer texel offset (dx, dy) lies at
  ``(dx·sx, dy·sy, strength·(h(dx, dy) − h))`` relative to the centre, where
  ``(sx, sy) = texel_size`` is the spacing of the samples in the same length unit as
  ``strength · h``. With the default ``texel_size=(1, 1)``, ``strength`` is the height of h = 1
  measured in texels (the thesis' ``scale = 64`` is ``strength=64``); with
  ``texel_size=(1/W, 1/H)`` it is measured in UV units (as a tracer's depth is).
- Image arrays are (H, W) with row 0 at the top (as EXR stores them).

Schemes (``scheme=``)
---------------------
``2``
    one-sided: ``normalize(cross(r̂, â))`` of the right and upper neighbour vectors (3 reads).
``4``
    Listing 6: the 2-scheme turned four times around the centre, the four cross products of
    the normalised vectors summed and normalised (5 reads). It equals
    ``Σ cross(v̂ᵢ, v̂ᵢ₊₁)`` over the ring right, up, left, down (counter-clockwise).
``8``
    "4er rotiert": the 4-scheme on the direct neighbours and again, turned by 45°, on the
    diagonal ones; both results normalised, summed and normalised (9 reads, 11 normalisations,
    8 cross products, as in the thesis' table).
``"central"``
    central differences, ``(−s·(h_r − h_l)/(2 sx), −s·(h_u − h_d)/(2 sy), 1)`` normalised
    (4 reads, no centre).
``"sobel"``
    the Sobel gradient (weights 1, 2, 1 across, divided by 8 texels) (8 reads, no centre).

All schemes return the exact normal of a linear field. Edge texels of an image are clamped
(``wrap=False``) or wrapped around (``wrap=True``).
"""

import numpy as np

from .params import Param

SCHEMES = (2, 4, 8, "central", "sobel")
DEFAULT_SCHEME = 4

# The parameters (group sockets, OSL metadata); strength has the unit of the texel size.
STRENGTH = Param("Strength", 0.05, -1e6, 1e6, unit="UV units",
                 description="height of h = 1 above h = 0; negative values invert the relief",
                 keyword="strength", osl="Strength")
TEXEL_U = Param("Texel U", 1 / 256, 1e-6, 1e6, unit="UV units",
                description="distance to the left and right neighbour (1 / image width)", osl="TexelU")
TEXEL_V = Param("Texel V", 1 / 256, 1e-6, 1e6, unit="UV units",
                description="distance to the upper and lower neighbour (1 / image height)", osl="TexelV")
PARAMS = (STRENGTH, TEXEL_U, TEXEL_V)
STRENGTH_RANGE = (STRENGTH.min, STRENGTH.max)
TEXEL_RANGE = (TEXEL_U.min, TEXEL_U.max)  # each of (sx, sy); > 0

# Neighbour offsets (dx, dy) in texels, +x right, +y up; shared with the node-group builder.
RIGHT, UP, LEFT, DOWN = (1, 0), (0, 1), (-1, 0), (0, -1)
DIRECT_RING = (RIGHT, UP, LEFT, DOWN)                   # counter-clockwise
DIAGONAL_RING = ((1, 1), (-1, 1), (-1, -1), (1, -1))    # the same ring turned by 45°


def check_scheme(scheme, param="scheme"):
    """The scheme as stored in :data:`SCHEMES` (``"4"`` → ``4``); ``ValueError`` otherwise."""
    value = scheme
    if isinstance(value, str) and value.strip().isdigit():
        value = int(value)
    if isinstance(value, str):
        value = value.strip().lower()
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = int(value)
    if value not in SCHEMES:
        raise ValueError(f"{param}={scheme!r}: allowed are {', '.join(str(s) for s in SCHEMES)}")
    return value


def parse_number(text, param):
    """``text`` (a command-line value) as a float; ``ValueError`` naming ``param`` otherwise.

    Ranges (and NaN or infinity) are left to the check of the parameter itself.
    """
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{param}={text!r}: must be a number") from None


def check_strength(strength, param="strength"):
    value = float(strength)
    low, high = STRENGTH_RANGE
    if not (low <= value <= high):  # also refuses NaN
        raise ValueError(f"{param}={strength!r}: allowed is {low:g} to {high:g} (height of h=1 in texel-size units)")
    return value


def check_texel_size(texel_size, param="texel_size"):
    try:
        sx, sy = (float(v) for v in texel_size)
    except (TypeError, ValueError):
        raise ValueError(f"{param}={texel_size!r}: must be two numbers (sx, sy)") from None
    low, high = TEXEL_RANGE
    for value in (sx, sy):
        if not (low <= value <= high):
            raise ValueError(f"{param}={texel_size!r}: each value must be {low:g} to {high:g}")
    return sx, sy


def scheme_offsets(scheme):
    """Integer texel offsets (dx, dy) a scheme reads, +X right, +Y up; (0, 0) is the centre."""
    scheme = check_scheme(scheme)
    if scheme == 2:
        return ((0, 0), RIGHT, UP)
    if scheme == 4:
        return ((0, 0),) + DIRECT_RING
    if scheme == 8:
        return ((0, 0),) + DIRECT_RING + DIAGONAL_RING
    if scheme == "central":
        return DIRECT_RING
    return DIRECT_RING + DIAGONAL_RING  # sobel


def normalize(v):
    """Unit vectors of ``v`` (..., 3) in float32; a zero vector becomes (0, 0, 1)."""
    v = np.asarray(v, np.float32)
    length = np.sqrt(np.sum(v * v, axis=-1, dtype=np.float32), dtype=np.float32)[..., None]
    zero = length == 0
    out = v / np.where(zero, np.float32(1), length)
    return np.where(zero, np.array([0, 0, 1], np.float32), out).astype(np.float32)


def _neighbour_vector(sample, h0, offset, sx, sy, strength):
    dx, dy = offset
    dz = (sample(dx, dy) - h0) * strength
    return np.stack(np.broadcast_arrays(np.float32(dx * sx), np.float32(dy * sy), dz), -1).astype(np.float32)


def _ring_normal(sample, h0, ring, sx, sy, strength):
    """Σ cross(v̂ᵢ, v̂ᵢ₊₁) around ``ring`` (counter-clockwise), not normalised."""
    units = [normalize(_neighbour_vector(sample, h0, o, sx, sy, strength)) for o in ring]
    total = np.zeros_like(units[0])
    for index in range(len(units)):
        total = total + np.cross(units[index], units[(index + 1) % len(units)]).astype(np.float32)
    return total


def normal_from_samples(sample, *, scheme=DEFAULT_SCHEME, strength=1.0, texel_size=(1.0, 1.0)):
    """Unit normals (..., 3) float32 from ``sample(dx, dy)`` → heights (...) at integer offsets.

    The core of every scheme; :func:`normal_map` and :func:`normal_at` supply ``sample``.
    """
    scheme = check_scheme(scheme)
    strength = np.float32(check_strength(strength))
    sx, sy = (np.float32(v) for v in check_texel_size(texel_size))
    f32 = lambda dx, dy: np.asarray(sample(dx, dy), np.float32)  # noqa: E731
    if scheme in (2, 4, 8):
        h0 = f32(0, 0)
        if scheme == 2:
            r = normalize(_neighbour_vector(f32, h0, RIGHT, sx, sy, strength))
            a = normalize(_neighbour_vector(f32, h0, UP, sx, sy, strength))
            return normalize(np.cross(r, a))
        direct = _ring_normal(f32, h0, DIRECT_RING, sx, sy, strength)
        if scheme == 4:
            return normalize(direct)
        diagonal = _ring_normal(f32, h0, DIAGONAL_RING, sx, sy, strength)
        return normalize(normalize(direct) + normalize(diagonal))
    if scheme == "central":
        gx = (f32(1, 0) - f32(-1, 0)) / (np.float32(2) * sx)
        gy = (f32(0, 1) - f32(0, -1)) / (np.float32(2) * sy)
    else:  # sobel
        right = f32(1, 1) + np.float32(2) * f32(1, 0) + f32(1, -1)
        left = f32(-1, 1) + np.float32(2) * f32(-1, 0) + f32(-1, -1)
        up = f32(1, 1) + np.float32(2) * f32(0, 1) + f32(-1, 1)
        down = f32(1, -1) + np.float32(2) * f32(0, -1) + f32(-1, -1)
        gx = (right - left) / (np.float32(8) * sx)
        gy = (up - down) / (np.float32(8) * sy)
    return normal_from_gradient(gx, gy, strength)


def normal_from_gradient(dh_dx, dh_dy, strength=1.0):
    """Unit normals of ``z = strength · h`` from its gradient: ``normalize(−s·∂h/∂x, −s·∂h/∂y, 1)``.

    ``dh_dx``, ``dh_dy``: arrays (...) per unit length of x and y (+Y up). The analytic judge.
    """
    s = np.float32(strength)
    gx, gy = np.broadcast_arrays(np.asarray(dh_dx, np.float32), np.asarray(dh_dy, np.float32))
    return normalize(np.stack([-s * gx, -s * gy, np.ones_like(gx)], -1))


BAND_ROWS = 256  # rows per step of normal_map: progress between steps, and bounded temporaries


def normal_map(height, *, scheme=DEFAULT_SCHEME, strength=1.0, wrap=False, texel_size=(1.0, 1.0), progress=None):
    """Tangent-space unit normals (H, W, 3) float32 of a height image ``height`` (H, W).

    Row 0 is the top of the image; +X is to the right (increasing column), +Y up (towards
    row 0), +Z out of the surface. ``texel_size`` = (sx, sy) is the spacing of texels in the
    unit of ``strength`` (default: texels). Edges clamp, or wrap around with ``wrap=True``.
    The rows are computed in bands of :data:`BAND_ROWS` (the same numbers as all at once);
    ``progress(fraction)`` (0 < fraction ≤ 1) is called after each band.
    """
    height = np.asarray(height)
    if height.ndim != 2 or height.shape[0] < 1 or height.shape[1] < 1:
        raise ValueError(f"height: must be a 2D array (H, W), got shape {height.shape}")
    height = height.astype(np.float32)
    if not np.isfinite(height).all():
        raise ValueError(f"height: {int((~np.isfinite(height)).sum())} values are NaN or infinite")
    rows, cols = height.shape
    padded = np.pad(height, 1, mode="wrap" if wrap else "edge")
    normals = np.empty((rows, cols, 3), np.float32)
    for top in range(0, rows, BAND_ROWS):
        count = min(BAND_ROWS, rows - top)

        def sample(dx, dy):  # +dy is up, i.e. towards row 0
            return padded[top + 1 - dy:top + 1 - dy + count, 1 + dx:1 + dx + cols]

        normals[top:top + count] = normal_from_samples(sample, scheme=scheme, strength=strength,
                                                       texel_size=texel_size)
        if progress is not None:
            progress((top + count) / rows)
    return normals


def normal_at(sample_height, uv, *, scheme=DEFAULT_SCHEME, texel=(1 / 256, 1 / 256), strength=1.0):
    """Unit normals (..., 3) at UV points ``uv`` (..., 2) of a height function.

    ``sample_height(uv)`` maps UV points (..., 2) to heights (...). Neighbours are read at
    ``uv + (dx·du, dy·dv)`` (float32 sums, as in the shaders) with ``texel = (du, dv)`` in UV
    units, so ``strength`` is in UV units too: the normal of ``z = strength · h(u, v)``.
    This is the numpy twin of the node builder ``normal_from_height`` and of the OSL
    ``bumpkit_normal_*`` helpers; a tracer calls it at its hit points.
    """
    uv = np.asarray(uv, np.float32)
    du, dv = check_texel_size(texel, "texel")
    step = {offset: np.array([offset[0] * du, offset[1] * dv], np.float32)
            for offset in scheme_offsets(scheme)}

    def sample(dx, dy):
        offset = step.get((dx, dy))
        if offset is None:  # not listed by the scheme (never happens)
            offset = np.array([dx * du, dy * dv], np.float32)
        return sample_height(uv + offset)

    return normal_from_samples(sample, scheme=scheme, strength=strength, texel_size=(du, dv))


def angle_deg(a, b):
    """Angle in degrees between the vectors ``a`` and ``b`` (..., 3), accurate near 0 (atan2).

    NaN where either vector is zero or not finite, so a missing normal never passes as 0°.
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    angle = np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))
    valid = (np.linalg.norm(a, axis=-1) > 0) & (np.linalg.norm(b, axis=-1) > 0)
    return np.where(valid, angle, np.nan)
