# SPDX-License-Identifier: GPL-3.0-or-later
"""Procedural brick field: the numpy reference (thesis §4.2, Listings 4 and 5).

The tile spans UV 0..1 and holds ``bricks_x`` × ``bricks_y`` cells. A cell is a brick plus the
mortar on its high-u side and its high-v side; ``mortar`` is the mortar's share of the cell in
each axis (the thesis' padding percentage / 100), so the head joints (between the bricks of a
row) are ``bricks_y / bricks_x`` times as wide as the bed joints (between rows) in UV units.
With ``equal_joints`` both are ``mortar / bricks_y`` UV units wide: ``mortar`` is then the bed
joint's share of the row height and the head joint takes the same width (at most the whole
cell); on a UV map with one scale in u and v the joints are then equal in scene units too.
Every odd row (row 1, 3, …, counted from
v = 0) is shifted by half a cell towards -u.

Per point the field gives the thesis' context channels:

- ``id``: ``row * ceil(bricks_x) + column`` (a whole number stored as float32), unique per
  brick in the tile and stable for all its points; mortar points carry the id of their cell;
- ``local_uv``: 0..1 inside the brick; inside mortar pieces as Listing 5 (the strip above a
  row runs u over the whole cell and v across the strip; the piece beside a brick runs u
  across the piece and v like the brick);
- ``mask``: 1 on bricks, 0 on mortar;
- ``height``: 1 is the top (DESIGN convention). A brick top is ``1 - height_variance * r0 -
  tilt * ramp / 2`` where ``ramp`` (0..|tx|+|ty|) is a plane through the brick with random
  slopes tx, ty in -1..1 about both in-plane axes, zero at the brick's highest edge; mortar
  lies at ``1 - mortar_depth``; a bevel of ``bevel`` UV units blends from mortar to top with
  the smoothstep profile t²(3 - 2t) of the distance to the brick edge. Clamped to 0..1;
- ``color``: ``brick_color + color_variance * (2 r - 1)`` per channel (clamped to 0..1) on
  bricks, ``mortar_color`` on mortar.

Random values come from the Jenkins lookup3 hash of the float bits of (id, seed, k) — the hash
of Blender's White Noise texture (3D: value = hash3(p), colour = (hash3(p), hash4(p, 1),
hash4(p, 2))) and OSL's ``hashnoise`` — so the node group, OSL and numpy draw the same numbers
bit for bit: r0, tx, ty from p = (id, seed, 0), the colour from p = (id, seed, 1).

Tiling: UV is wrapped into the tile first, so the field is periodic with period 1 in u and v.
With integer counts every brick is whole across the border (the shifted brick that leaves the
tile at u = 1 re-enters at u = 0 with the same id); with an even ``bricks_y`` the row bond
continues across v = 1 as well (an odd count stacks two unshifted rows at the border).
Fractional counts: the last column / row is cut by the border, ids stay unique (columns
0..ceil(bricks_x)-1) and the wrapped piece of a shifted row shares the id of that row's first
brick.

All arithmetic is float32 in the order the node group uses, so that Cycles' SVM matches bit for
bit; discrete quantities avoid divisions (GPU division is not correctly rounded).
"""

import numpy as np

from .params import Param

F = np.float32
TINY = F(1e-6)  # clamp of the mortar and brick denominators in the local UV
TINY_BEVEL = F(1e-9)


def _param(name, default, low, high, keyword, **more):
    return Param(name, default, low, high, keyword=keyword, osl=name.replace(" ", ""), **more)


# The parameters of :func:`brick_field` (its keywords), the group's inputs and the OSL script's.
PARAMS = (
    _param("Bricks X", 4.0, 1.0, 1e4, "bricks_x", unit="cells per tile", description="brick count along U"),
    _param("Bricks Y", 8.0, 1.0, 1e4, "bricks_y", unit="rows per tile",
           description="row count along V; odd rows are shifted by half a brick"),
    _param("Mortar", 0.1, 0.0, 1.0, "mortar", unit="share of the cell",
           description="mortar width in each axis as a share of the cell (thesis: padding %/100); "
                       "with Equal Joints the bed joint's share of the row height"),
    _param("Equal Joints", False, 0, 1, "equal_joints", socket_type="NodeSocketBool",
           description="head joints (between the bricks of a row) as wide as the bed joints (between rows) "
                       "in UV units, instead of the same share of the cell"),
    _param("Mortar Depth", 0.5, 0.0, 1.0, "mortar_depth", unit="height units", description="mortar lies at 1 - depth"),
    _param("Bevel", 0.0, 0.0, 0.5, "bevel", unit="UV units",
           description="width of the smooth (smoothstep) edge from mortar to brick top"),
    _param("Height Variance", 0.1, 0.0, 1.0, "height_variance", unit="height units",
           description="largest random lowering of a brick"),
    _param("Tilt", 0.1, 0.0, 1.0, "tilt", unit="height units",
           description="largest height drop across a brick from its random tilt about both in-plane axes"),
    _param("Color Variance", 0.1, 0.0, 1.0, "color_variance", unit="per channel",
           description="largest random colour offset"),
    _param("Seed", 0, -1000000, 1000000, "seed", description="seed of the per-brick random values",
           socket_type="NodeSocketInt"),
)
COLORS = (
    _param("Brick Color", (0.45, 0.16, 0.08), 0.0, 1.0, "brick_color", socket_type="NodeSocketColor",
           description="linear RGB"),
    _param("Mortar Color", (0.55, 0.53, 0.5), 0.0, 1.0, "mortar_color", socket_type="NodeSocketColor",
           description="linear RGB"),
)
DEFAULTS = {param.keyword: param.default for param in (*PARAMS, *COLORS)}


def keyword_values(values):
    """The :func:`brick_field` keywords of ``values`` given by parameter name (others are left out)."""
    return {param.keyword: values[param.name] for param in (*PARAMS, *COLORS) if param.name in values}

# ---------------------------------------------------------------------------------------------
# the hash (Jenkins lookup3, as in Blender's White Noise texture and OSL's hashnoise)


def _rot(x, k):
    return ((x << np.uint32(k)) | (x >> np.uint32(32 - k))).astype(np.uint32, copy=False)


def _mix(a, b, c):
    a = a - c; a ^= _rot(c, 4); c = c + b
    b = b - a; b ^= _rot(a, 6); a = a + c
    c = c - b; c ^= _rot(b, 8); b = b + a
    a = a - c; a ^= _rot(c, 16); c = c + b
    b = b - a; b ^= _rot(a, 19); a = a + c
    c = c - b; c ^= _rot(b, 4); b = b + a
    return a, b, c


def _final(a, b, c):
    c ^= b; c = c - _rot(b, 14)
    a ^= c; a = a - _rot(c, 11)
    b ^= a; b = b - _rot(a, 25)
    c ^= b; c = c - _rot(b, 16)
    a ^= c; a = a - _rot(c, 4)
    b ^= a; b = b - _rot(a, 14)
    c ^= b; c = c - _rot(b, 24)
    return c


def _bits(x):
    return np.ascontiguousarray(np.asarray(x, F)).view(np.uint32)


def hash_uint(*keys):
    """Jenkins lookup3 hash of 3 or 4 uint32 arrays (broadcast) → uint32 (Blender's hash_uint3/4)."""
    keys = np.broadcast_arrays(*[np.asarray(k, np.uint32) for k in keys])
    with np.errstate(over="ignore"):
        start = np.uint32((0xDEADBEEF + (len(keys) << 2) + 13) & 0xFFFFFFFF)
        a = np.full(keys[0].shape, start, np.uint32)
        b, c = a.copy(), a.copy()
        if len(keys) == 3:
            a = a + keys[0]; b = b + keys[1]; c = c + keys[2]
        elif len(keys) == 4:
            a = a + keys[0]; b = b + keys[1]; c = c + keys[2]
            a, b, c = _mix(a, b, c)
            a = a + keys[3]
        else:
            raise ValueError(f"keys: {len(keys)} given, allowed are 3 or 4")
        return _final(a, b, c)


def hash_to_float(h):
    """uint32 → float32 in 0..1: float(n) · (1 / float(0xFFFFFFFF)), as Blender and OSL round it."""
    return np.asarray(h, np.uint32).astype(F) * F(1.0 / 4294967296.0)


def white_noise3(p):
    """Blender's White Noise 3D of float32 points ``p`` (..., 3): (value (...), colour (..., 3))."""
    k = _bits(p)
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    value = hash_to_float(hash_uint(kx, ky, kz))
    color = np.stack([value,
                      hash_to_float(hash_uint(kx, ky, kz, _bits(F(1.0)))),
                      hash_to_float(hash_uint(kx, ky, kz, _bits(F(2.0))))], -1)
    return value, color


def brick_random(brick_id, seed):
    """Per-brick random values (r0, tx, ty, colour r (…, 3)) for float32 ids, all from the hash."""
    brick_id = np.asarray(brick_id, F)
    seed = np.broadcast_to(F(seed), brick_id.shape)
    r0, a = white_noise3(np.stack([brick_id, seed, np.zeros_like(brick_id)], -1))
    _, color = white_noise3(np.stack([brick_id, seed, np.ones_like(brick_id)], -1))
    tx = F(2.0) * a[..., 1] - F(1.0)
    ty = F(2.0) * a[..., 2] - F(1.0)
    return r0, tx, ty, color


# ---------------------------------------------------------------------------------------------
# the field

def check_params(**params):
    """Refuse out-of-range parameters with a message naming parameter, value and range."""
    ranges = {param.keyword: (param.min, param.max) for param in PARAMS}
    for name, value in params.items():
        if name in ("brick_color", "mortar_color"):
            rgb = np.asarray(value, float)
            if rgb.shape != (3,) or not np.all((rgb >= 0) & (rgb <= 1)):
                raise ValueError(f"{name}={value!r}: allowed is an RGB triple with components 0 to 1")
            continue
        if name == "equal_joints":
            if value not in (0, 1):  # also False, True, 0.0, 1.0
                raise ValueError(f"{name}={value!r}: allowed are False and True")
            continue
        if name not in ranges:
            raise ValueError(f"{name}: unknown brick parameter; allowed are {', '.join(DEFAULTS)}")
        lo, hi = ranges[name]
        try:
            if isinstance(value, (str, bytes)):
                raise TypeError(name)
            number = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}={value!r}: allowed is a number {lo:g} to {hi:g}") from None
        if not (np.isfinite(number) and lo <= number <= hi):
            raise ValueError(f"{name}={value!r}: allowed is {lo:g} to {hi:g}")
        if name == "seed" and number != int(number):
            raise ValueError(f"{name}={value!r}: allowed is a whole number {lo:g} to {hi:g}")


def mortar_shares(mortar, bricks_x, bricks_y, equal_joints):
    """The mortar's share of the cell along u and along v (float32 scalars or arrays).

    Along v it is ``mortar``; along u it is ``mortar`` too, or with ``equal_joints`` (0 or 1)
    ``min(mortar · bricks_x / bricks_y, 1)``, the share that makes the head joint as wide in UV
    units as the bed joint. Mixed as ``a·(1 - e) + b·e``, exact for e = 0 and e = 1.
    """
    m, e = F(mortar), F(equal_joints)
    equal = np.minimum(m * F(bricks_x) / F(bricks_y), F(1.0))
    return m * (F(1.0) - e) + equal * e, m


def brick_cells(u, v, bricks_x, bricks_y):
    """Cell coordinates of UV points (float32 arrays of one shape).

    Returns (fx, fy, row, col, id): ``fx``, ``fy`` the position inside the cell in cell units
    (0..1), ``row``, ``col`` whole-number float32 arrays and ``id = row * ceil(bricks_x) + col``.
    """
    u, v = np.asarray(u, F), np.asarray(v, F)
    cx, cy = F(bricks_x), F(bricks_y)
    x = u - np.floor(u)
    y = v - np.floor(v)
    big_x = x * cx
    big_y = y * cy
    row = np.floor(big_y)
    fy = big_y - row
    parity = row - F(2.0) * np.floor(row * F(0.5))
    shifted = big_x + parity * F(0.5)
    column = np.floor(shifted)
    fx = shifted - column
    n = np.ceil(cx)
    col = column - n * (column > n - F(0.5)).astype(F)  # the piece that wrapped past u = 1
    return fx, fy, row, col, row * n + col


def brick_field(u, v, **params):
    """The brick field at UV points ``u``, ``v`` (float arrays of one shape, any range).

    ``params`` (see :data:`DEFAULTS`; units as in :data:`PARAMS`): bricks_x,
    bricks_y (cells per tile), mortar (share of the cell, 0..1), equal_joints (head joints as
    wide as bed joints, see the module docstring), mortar_depth (height units),
    bevel (UV units), height_variance, tilt (height units), color_variance (per channel), seed,
    brick_color, mortar_color (linear RGB).

    Returns a dict of float32 arrays: ``height`` (shape of u), ``color`` (..., 3), ``id``,
    ``local_uv`` (..., 2), ``mask``.
    """
    check_params(**params)
    p = {**DEFAULTS, **params}
    fx, fy, row, col, brick_id = brick_cells(u, v, p["bricks_x"], p["bricks_y"])
    one = F(1.0)
    mx, my = mortar_shares(p["mortar"], p["bricks_x"], p["bricks_y"], p["equal_joints"])
    bx, by = one - mx, one - my  # the brick's share of the cell along u and v
    in_x = (fx < bx).astype(F)
    in_y = (fy < by).astype(F)
    mask = in_x * in_y
    strip = one - in_y  # the mortar strip above the row

    brick_u, brick_v = fx / np.maximum(bx, TINY), fy / np.maximum(by, TINY)
    side_u = (fx - bx) / np.maximum(mx, TINY)  # the piece beside the brick
    strip_v = (fy - by) / np.maximum(my, TINY)
    mortar_u = side_u * (one - strip) + fx * strip
    mortar_v = brick_v * (one - strip) + strip_v * strip
    lu = mortar_u * (one - mask) + brick_u * mask
    lv = mortar_v * (one - mask) + brick_v * mask

    r0, tx, ty, rgb = brick_random(brick_id, p["seed"])
    half = F(0.5)
    ramp = (np.abs(tx) * half - tx * (lu - half)) + (np.abs(ty) * half - ty * (lv - half))
    top = one - F(p["height_variance"]) * r0 - F(p["tilt"]) * half * ramp
    mortar_level = one - F(p["mortar_depth"])

    dx = np.minimum(fx, bx - fx) / F(p["bricks_x"])
    dy = np.minimum(fy, by - fy) / F(p["bricks_y"])
    t = np.clip(np.minimum(dx, dy) / np.maximum(F(p["bevel"]), TINY_BEVEL), F(0.0), one)
    profile = t * t * (F(3.0) - F(2.0) * t)
    height = mortar_level + (mask * profile) * (top - mortar_level)
    height = np.maximum(np.minimum(height, one), F(0.0))

    base = np.asarray(p["brick_color"], F)
    brick_rgb = np.clip(base + F(p["color_variance"]) * (F(2.0) * rgb - one), F(0.0), one)
    mortar_rgb = np.asarray(p["mortar_color"], F)
    color = mortar_rgb * (one - mask)[..., None] + brick_rgb * mask[..., None]
    return {"height": height.astype(F), "color": color.astype(F), "id": brick_id.astype(F),
            "local_uv": np.stack([lu, lv], -1).astype(F), "mask": mask.astype(F)}


def brick_height(u, v, **params):
    """Only the height of :func:`brick_field` (the tracer's height source)."""
    return brick_field(u, v, **params)["height"]


def pixel_centre_uv(width, height):
    """UV of pixel centres of an image that shows the tile, row 0 at the top: (u, v) each (H, W)."""
    u = ((np.arange(width) + 0.5) / width).astype(F)
    v = ((np.arange(height) + 0.5) / height).astype(F)[::-1]
    return np.broadcast_to(u[None, :], (height, width)), np.broadcast_to(v[:, None], (height, width))


# ---------------------------------------------------------------------------------------------
# DSPatch variation (thesis §4.4.3): patches of a baked DSPatchmap on bricks and as a heightmap
#
# A patchmap holds ``columns × rows`` patches of ``size²`` texels (``addon.core.patchmap.Layout``);
# patch k is read at its local (s, t) ∈ [0, 1]² with bilinear filtering between texel centres,
# (0, 0) the centre of its bottom-left texel and (1, 1) of its top-right one, so a lookup never
# blends in a neighbour and reaches the patch border (0 for "zero" borders) exactly.

def patch_index(brick_id, seed, count):
    """Patch per brick: ``min(floor(r · count), count - 1)`` with r the White Noise 3D value at
    (id, seed, 2) — the hash of the brick's other random values, a third stream."""
    brick_id = np.asarray(brick_id, F)
    seeds = np.broadcast_to(F(seed), brick_id.shape)
    r, _ = white_noise3(np.stack([brick_id, seeds, np.full_like(brick_id, 2.0)], -1))
    return np.minimum(np.floor(r * F(count)), F(count - 1)).astype(F)


def patch_uv(k, s, t, columns, rows, size):
    """Image UV (v up) of local (s, t) of patch k (float32 arrays), in the node group's order."""
    k, s, t = (np.asarray(a, F) for a in (k, s, t))
    row = np.floor((k + F(0.5)) / F(columns))
    col = k - row * F(columns)
    span = F(size - 1)
    u = (col * F(size) + F(0.5) + s * span) / F(columns * size)
    v = F(1.0) - (row * F(size) + F(0.5) + (F(1.0) - t) * span) / F(rows * size)
    return u, v


def sample_patch(heights, k, s, t, columns, rows, size):
    """Bilinear read of patch k at local (s, t) from the patchmap ``heights`` (rows·size,
    columns·size), row 0 at the top; s, t are clamped to 0..1."""
    s = np.clip(np.asarray(s, F), 0, 1)
    t = np.clip(np.asarray(t, F), 0, 1)
    u, v = patch_uv(k, s, t, columns, rows, size)
    image = np.asarray(heights, F)
    height, width = image.shape
    x = u * F(width) - F(0.5)
    y = (F(1.0) - v) * F(height) - F(0.5)  # rows from the top
    x0 = np.clip(np.floor(x), 0, width - 1)
    y0 = np.clip(np.floor(y), 0, height - 1)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(int), y0.astype(int)
    x1, y1 = np.minimum(x0 + 1, width - 1), np.minimum(y0 + 1, height - 1)
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return (top * (1 - fy) + bottom * fy).astype(F)


def vary_bricks(field, heights, columns, rows, size, *, intensity=0.05, mortar_intensity=0.0, seed=0.0,
                mask=None):
    """Use case 1: the brick height plus a per-brick patch scaled by an intensity mask.

    ``field``: a :func:`brick_field` result; ``mask`` (default: the brick mask) selects where
    ``intensity`` applies, elsewhere ``mortar_intensity`` (so by default the mortar stays flat
    and the bricks turn rough). Patch per brick from :func:`patch_index`, read at the brick's
    local UV. The height is clamped to 0..1 (the tracer's range, as the brick height itself).
    Returns (height, patch value), float32.
    """
    mask = field["mask"] if mask is None else np.asarray(mask, F)
    k = patch_index(field["id"], seed, columns * rows)
    value = sample_patch(heights, k, field["local_uv"][..., 0], field["local_uv"][..., 1], columns, rows, size)
    weight = mask * F(intensity) + (F(1.0) - mask) * F(mortar_intensity)
    height = np.maximum(np.minimum(field["height"] + weight * value, F(1.0)), F(0.0))
    return height.astype(F), value


def patch_heightmap(u, v, heights, columns, rows, size, *, cells=(4, 4), seed=0.0, amplitude=1.0, offset=0.5):
    """Use case 2: a heightmap made only of patches, ``cells`` (nx, ny) per tile, no seams.

    Four layers of cells, shifted by half a cell in u, v or both, each cell showing the patch
    of its own hash; layer weights sin²(π x)·sin²(π y) (x, y the cell-local position, shifted
    per layer) sum to 1 and vanish on each layer's own cell borders, so every border is
    blended away. Height = ``offset + amplitude · Σ weight · patch``. Periodic for whole
    ``cells``. Returns float32 of the shape of u.
    """
    u, v = np.asarray(u, F), np.asarray(v, F)
    nx, ny = F(cells[0]), F(cells[1])
    total = np.zeros(u.shape, F)
    for layer, (ox, oy) in enumerate(((0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5))):
        x = (u - np.floor(u)) * nx + F(ox)
        y = (v - np.floor(v)) * ny + F(oy)
        cx, cy = np.floor(x), np.floor(y)
        cx = cx - nx * (cx > nx - F(0.5)).astype(F)  # the shifted layer's last cell wraps
        cy = cy - ny * (cy > ny - F(0.5)).astype(F)
        s, t = x - np.floor(x), y - np.floor(y)
        cell = cy * nx + cx + F(layer) * nx * ny
        k = patch_index(cell, seed, columns * rows)
        wx = np.sin(F(np.pi) * s) ** 2
        wy = np.sin(F(np.pi) * t) ** 2
        total = total + (wx * wy).astype(F) * sample_patch(heights, k, s, t, columns, rows, size)
    return (F(offset) + F(amplitude) * total).astype(F)
