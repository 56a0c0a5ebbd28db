# SPDX-License-Identifier: GPL-3.0-or-later
"""Cone maps of a height image, for cone step mapping (numpy, no ``bpy``).

A cone map stores per texel the *cone ratio* ``c``: the widest upward cone with its apex on the
texel's height that no other texel rises into (conservative cones, Dummer 2006, "Cone Step
Mapping: An Iterative Ray-Heightfield Intersection Algorithm"; the ratio is the cone's radius
per unit of height). For texels ``x``, ``y`` with heights ``H``:

    c(x) = min over y with H(y) > H(x) of |y - x| / (H(y) - H(x))

in UV units per unit of height (the image spans one UV unit, so ``|y - x|`` is in texels over
the image size); ``CONE_MAX`` where nothing is higher. A ray at height ``h`` above the point
``q`` (``f = h - H(q) > 0``) that moves ``s`` UV units sideways per unit of height can then
drop by ``c·f / (c + s)`` without meeting the texels (see ``core.pom``).

A *relaxed* cone (Policarpo and Oliveira 2007, GPU Gems 3 ch. 18: a ray inside it may enter the
surface, but only once, and a short search between the last point above and the first below finds
the hit) may hold texels, as long as no downward ray inside it leaves the relief again. A ray
leaves the relief only where the surface descends along its heading, so the relaxed bake is the
conservative one over fewer texels: a texel ``y`` bounds the cone of ``x`` only where one of its
neighbours lower than ``y`` lies within 90° of the heading ``y - x`` (widened by the angle a texel
spans from ``x``); flat tops and faces turned towards ``x`` do not count. The directions are
tracked within ``RELAXED_EXACT_RADIUS``; further away every texel that descends somewhere counts.
(Bán, Valasek, Bálint and Vad 2024 show that the original construction is not exact and give an
exact one; the construction here is this module's own.)

The bake is vectorised and ``O(N log N)`` for N texels, in float32: exact over the texels within
``EXACT_RADIUS`` (Chebyshev distance), then over rings ``(r, R]`` bounded by the highest texel
within ``R`` (a running maximum grown ring by ring, the max-mip idea of Valasek and Bán 2022,
"Quick Cone Map Generation on the GPU") and the ring's nearest distance ``r + 1``, stopping at the
first ring that can narrow no cone (its nearest texels too far for the rise left to the image's
top). Every bound is a true lower bound of the exact ratio, so the cones stay conservative, only
narrower far away.

Between texel centres a bilinear read blends heights and ratios, and a blended cone is not
conservative any more (Bán, Valasek, Bálint and Vad 2024, "Robust Cone Step Mapping", EGSR): each
cone is narrowed to the narrowest of its 3 × 3 neighbours (both kinds), and the tracer steps at
least a minimum step and keeps a bracket, so a step that does cross the surface is refined like a
linear step.
"""

import numpy as np

F = np.float32
CONE_MAX = 4.0        # UV units per unit height: the ratio where no texel is higher (and the cap)
CONE_FLOOR = 1e-6     # the least ratio: a cone is never 0, so the tracers divide by c + s unguarded
EXACT_RADIUS = 3      # texels (Chebyshev) compared one by one
RING_GROWTH = 1.5     # outer radius / inner radius of the bounded rings
MAX_SIZE = 8192       # texels per side
KINDS = ("conservative", "relaxed")
RELAXED_EXACT_RADIUS = 6  # texels (Chebyshev) a relaxed bake compares one by one, with their directions


def check_kind(kind):
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r}: allowed are {', '.join(KINDS)}")
    return kind


def check_height_image(height, param="height"):
    """``height`` as a square (S, S) float64 array of finite values; ``ValueError`` (one line) otherwise."""
    array = np.asarray(height)
    if array.ndim != 2 or array.shape[0] != array.shape[1] or not 1 <= array.shape[0] <= MAX_SIZE:
        raise ValueError(f"{param}: shape {array.shape}: allowed is a square image of 1 to {MAX_SIZE} texels a side")
    if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
        raise ValueError(f"{param}: dtype {array.dtype}: allowed are real numbers")
    array = array.astype(np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{param}: {int((~np.isfinite(array)).sum())} texels are NaN or infinite: allowed are finite heights")
    return array


def _padded(image, pad, wrap):
    """``image`` (S, S) with ``pad`` texels more on every side: wrapped, or ``-inf`` (nothing there)."""
    return np.pad(image, pad, mode="wrap") if wrap else np.pad(image, pad, constant_values=-np.inf)


def _window_max(image, lo, hi, axis, wrap):
    """(S, S): ``out[i] = max(image[i + lo .. i + hi])`` along ``axis`` (``lo <= hi`` texels),
    wrapped or ``-inf`` beyond the border; a doubling table of slices, ``log2(hi - lo + 1)`` passes."""
    size, width = image.shape[axis], hi - lo + 1
    if wrap and width >= size:
        return np.broadcast_to(image.max(axis=axis, keepdims=True), image.shape)
    before, after = max(-lo, 0), max(hi, 0)
    pad = [(0, 0), (0, 0)]
    pad[axis] = (before, after)
    table = np.pad(image, pad, mode="wrap") if wrap else np.pad(image, pad, constant_values=-np.inf)

    def cut(array, start, length):
        index = [slice(None), slice(None)]
        index[axis] = slice(start, start + length)
        return array[tuple(index)]

    span = 1  # table[i] = max of the padded image over [i, i + span)
    while 2 * span <= width:
        table = np.maximum(cut(table, 0, table.shape[axis] - span), cut(table, span, table.shape[axis] - span))
        span *= 2
    start = before + lo
    return np.maximum(cut(table, start, size), cut(table, start + width - span, size))


def _square_max(image, radius, wrap):
    """Running maximum over the square of Chebyshev ``radius`` around each texel, (S, S)."""
    return _window_max(_window_max(image, -radius, radius, 0, wrap), -radius, radius, 1, wrap)


NEIGHBOURS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]


def _descending(image, wrap):
    """{(dy, dx): (S, S) bool} per neighbour offset: the neighbour is lower than the texel."""
    padded = _padded(image, 1, wrap)
    size = image.shape[0]
    return {(dy, dx): padded[1 + dy: 1 + dy + size, 1 + dx: 1 + dx + size] < image for dy, dx in NEIGHBOURS}


def _leaving_neighbours(dy, dx):
    """The neighbour offsets through which a downward ray heading along (dy, dx), from
    ``|(dy, dx)|`` texels away, may leave a texel: within 90° of the heading, widened by the
    angle one texel spans from there."""
    slack = np.arcsin(min(1.0, 1.0 / np.hypot(dy, dx)))
    heading = np.arctan2(dy, dx)
    return tuple(n for n in NEIGHBOURS
                 if abs((np.arctan2(*n) - heading + np.pi) % (2 * np.pi) - np.pi) < np.pi / 2 + slack)


def cone_ratios(height, *, wrap=True, exact_radius=None, growth=RING_GROWTH, bilinear=True, kind="conservative"):
    """Cone ratios (S, S) float32 of a square height image (S, S), row 0 on top.

    Heights in any unit of the tracer's height (1 top, 0 deepest); ratios in UV units per unit of
    height, at most ``CONE_MAX``. ``wrap``: the image tiles (REPEAT), else nothing lies beyond its
    border (EXTEND with the ray clamped to the tile). ``kind``: "conservative" (no texel rises
    into the cone) or "relaxed" (only texels where a ray could leave the relief again limit it,
    see the module docstring). One clear ``ValueError`` for a non-square, empty or non-finite image.

    Computed in float32 as slopes (rise per UV unit, the inverse ratio), maximised over the
    texels: the subtraction and the two divisions each round by at most half a float32 ulp, so
    a ratio is at most about 2e-7 of itself wider than the exact one.
    """
    check_kind(kind)
    image = check_height_image(height).astype(F)
    size = image.shape[0]
    if exact_radius is None:
        exact_radius = EXACT_RADIUS if kind == "conservative" else RELAXED_EXACT_RADIUS
    slope = np.full(image.shape, F(1.0 / CONE_MAX))
    reach = min(exact_radius, size // 2 if wrap else size - 1)
    padded = _padded(image, reach, wrap)
    descending = _descending(image, wrap) if kind == "relaxed" else None
    rise = np.empty_like(image)
    exits = {}  # neighbour offsets → the padded heights of the texels a ray may leave through them
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            if not (dy or dx):
                continue
            if descending is None:
                other = padded[reach + dy: reach + dy + size, reach + dx: reach + dx + size]
            else:  # the texel (dy, dx) away where a ray heading there may leave the relief, else -inf
                leaving = _leaving_neighbours(dy, dx)
                if leaving not in exits:
                    exits[leaving] = _padded(np.where(np.any([descending[n] for n in leaving], 0), image, -np.inf)
                                             .astype(F), reach, wrap)
                other = exits[leaving][reach + dy: reach + dy + size, reach + dx: reach + dx + size]
            np.subtract(other, image, out=rise)
            np.multiply(rise, F(size / np.hypot(dx, dy)), out=rise)
            np.maximum(slope, rise, out=slope)
    farthest = size // 2 if wrap else size - 1
    top = image.max()
    # beyond the exact reach: rings (r, R] bounded by the highest texel within R at distance r + 1;
    # a relaxed cone counts every texel that descends somewhere (its direction is not tracked)
    blockers = image if descending is None else np.where(np.any(list(descending.values()), 0), image, -np.inf)
    inner, grown, nearest = reach, 0, blockers
    while inner < farthest:
        # no ring from here on can narrow a cone: its nearest texels are r + 1 away and none is above ``top``
        if (slope * F((inner + 1) / size) >= top - image).all():
            break
        outer = min(max(inner + 1, int(np.ceil(inner * growth))), farthest)
        nearest = _square_max(nearest, outer - grown, wrap)  # highest texel within Chebyshev ``outer``
        grown = outer
        np.subtract(nearest, image, out=rise)
        np.multiply(rise, F(size / (inner + 1)), out=rise)
        np.maximum(slope, rise, out=slope)
        inner = outer
    ratio = np.minimum(F(1) / slope, F(CONE_MAX))
    if kind == "relaxed":  # the rings bound both kinds, at other radii: a relaxed cone holds the conservative one
        ratio = np.maximum(ratio, cone_ratios(image, wrap=wrap, growth=growth, bilinear=False))
    if bilinear:
        ratio = -_square_max(-ratio, 1, wrap)
    return np.maximum(ratio, F(CONE_FLOOR)).astype(F)


def cone_map(height, *, wrap=True, param="height", kind="conservative"):
    """(S, S, 2) float32: the height (channel 0, unchanged) and its cone ratios of ``kind``
    (channel 1); ``param`` names the height in the error of a bad image."""
    image = check_height_image(height, param)
    return np.stack([image.astype(F), cone_ratios(image, wrap=wrap, kind=kind)], -1)
