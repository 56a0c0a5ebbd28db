# SPDX-License-Identifier: GPL-3.0-or-later
"""Exact ray tracing of the procedural brick (Bevel 0): the numpy reference.

With Bevel 0 the brick height of :mod:`addon.core.brick` is piecewise planar: every brick top is
a tilted plane ``1 - height_variance·r0 - tilt·ramp/2`` over its rectangle (``ramp`` linear in
the brick's local UV) and the mortar a flat plane at ``1 - mortar_depth``. The view ray of the
POM tracer (:mod:`addon.core.pom`: ``uv(h) = uv + (h - reference)·p``, ``h`` from 1 down to 0,
same Depth and ``Z_MIN`` clamp) is therefore intersected exactly, piece by piece:

one *cell stage* takes the ray from the boundary it stands on (ray height ``h``) to the next
line its UV projection meets (a row line, a bed joint's edge, a head joint's edge of the row
the ray is in — odd rows shifted half a cell — or, for fractional counts, the tile border),
classifies the piece by the interval's midpoint with the brick procedure itself, and
intersects the ray with that piece's plane over the interval:

- the ray enters below the piece's top (``h - P ≤ 0`` at the boundary): it hits the piece's
  side wall there (the hit UV is the boundary, moved ``NUDGE`` cells into the piece so that
  colour and id read the wall's brick);
- the ray goes below the plane inside the interval: the hit is the linear root;
- the ray reaches ``h = 0`` (the bottom; bricks clamped at 0): the hit is there.

Lines closer than ``NUDGE`` cells ahead are skipped (the ray's sliver there is taken for the
next piece): float32 positions then never stall on the line just crossed. A ray needs one stage
per piece it crosses before the hit; :func:`cell_steps_bound` bounds that count. Past the
built count the ray stops at the last boundary reached (the hit is there, on the next piece's
edge), as the linear search stops at its last step.

All arithmetic is float32 in the order the node group uses. Shapes: ``uv`` (N, 2), ``view``
(N, 3) unit tangent-space vectors towards the eye; results (N,) or (N, 2).
"""

import math

import numpy as np

from . import brick as brick_core
from . import pom
from .params import Param

F = np.float32
NUDGE = 1e-4        # cells: lines this close ahead are skipped (float32 safety margin)
RATE_MIN = 1e-20    # clamp of the cell rate |d cell / d h| before dividing by it (a ray along an axis)
FAR = 1e6           # cells: the tile border of a whole count, never reached
CELL_STEPS = Param("Cell Steps", 8, 1, 64, unit="pieces", socket_type="NodeSocketInt", osl="CellSteps",
                   description="build-time count of brick / mortar pieces a ray may cross before its hit")
# the brick parameters the exact tracer reads: a bevel is refused, colours are read at the hit
TRACED = tuple(p for p in brick_core.PARAMS if p.keyword not in ("bevel", "color_variance"))


def check_exact(values):
    """Refuse brick keywords the exact tracer does not model (a bevel)."""
    brick_core.check_params(**values)
    bevel = values.get("bevel", brick_core.DEFAULTS["bevel"])
    if float(bevel) != 0.0:
        raise ValueError(f"bevel={bevel!r}: the exact brick tracer allows only 0 (use the step tracer for a bevel)")


def lowest_height(values):
    """The lowest height of the brick field with ``values`` (Bevel 0): the ray has hit by then."""
    p = {**brick_core.DEFAULTS, **values}
    return max(0.0, min(1.0 - p["mortar_depth"], 1.0 - p["height_variance"] - p["tilt"]))


def cell_steps_bound(depth, view_deg, values, tile=(1.0, 1.0)):
    """Cell stages that make the trace exact for every ray up to ``view_deg`` from the normal.

    The ray runs down to :func:`lowest_height`, so its UV projection is at most
    ``L = (1 - lowest)·depth·tan(θ)/tile`` long per axis (θ clamped as the tracer clamps
    ``view.z``), ``Lx = L·Bricks X``, ``Ly = L·Bricks Y`` cells. Every stage but the last ends on
    a line the ray crosses, so pieces = crossings + 1. Along an axis a length ``l`` crosses at
    most ``min(2·floor(l) + 2, floor(l / gap) + 1)`` lines (two per cell, ``gap`` apart at least:
    the smaller of the brick's and the mortar's share; one per cell without mortar). The ray
    touches at most ``floor(Ly) + 2`` rows, in each at most the head-joint lines of the whole
    ``Lx``, and the tile border (fractional Bricks X) ``floor(Lu) + 1`` times.

    With whole counts a tighter count holds, and the smaller is taken: the ray's projection is
    straight, so it meets each position along u at most once, there in one row; the head-joint
    lines it crosses are therefore distinct positions of the lines of both row parities (odd
    rows shifted half a cell) within ``Lx``, and the row and bed-joint lines distinct positions
    within ``Ly`` (:func:`_most_in_window`; windows widened by 2 ``NUDGE`` for the overshoot of
    each stage past its line).
    """
    p = {**brick_core.DEFAULTS, **values}
    z = max(math.cos(math.radians(view_deg)), pom.Z_MIN)
    reach = (1.0 - lowest_height(p)) * depth * math.sqrt(max(1.0 - z * z, 0.0)) / z
    lu, lv = reach / tile[0], reach / tile[1]
    mx, my = (float(s) for s in brick_core.mortar_shares(p["mortar"], p["bricks_x"], p["bricks_y"],
                                                        p["equal_joints"]))

    def lines(length, mortar_share):
        if not 0.0 < mortar_share < 1.0:
            return math.floor(length) + 1
        return min(2 * math.floor(length) + 2, math.floor(length / min(mortar_share, 1.0 - mortar_share)) + 1)

    ly, lx = lv * p["bricks_y"], lu * p["bricks_x"]
    rows = math.floor(ly) + 2
    borders = 0 if float(p["bricks_x"]).is_integer() else math.floor(lu) + 1
    bound = 1 + lines(ly, my) + rows * lines(lx, mx) + borders
    if float(p["bricks_x"]).is_integer() and float(p["bricks_y"]).is_integer():
        margin = 2.0 * NUDGE
        head_joints = _most_in_window([0.0, 1.0 - mx, 0.5, 1.5 - mx], lx + margin)
        bound = min(bound, 1 + _most_in_window([0.0, 1.0 - my], ly + margin) + head_joints)
    return bound


def _most_in_window(positions, length):
    """The most points of the periodic set ``positions + k`` (k whole) in a closed window
    ``length`` long (a window holding the most can start at one of them)."""
    points = np.unique(np.mod(np.asarray(positions, np.float64), 1.0))
    return int(max((np.floor(start + length - points) - np.ceil(start - points) + 1).sum() for start in points))


def _forward(coordinate, nudge):
    """Position in the tile (0..1) just ahead along the ray, so that a line just crossed is behind."""
    q = (coordinate + nudge).astype(F)
    return (q - np.floor(q)).astype(F)


def _line_ahead(position, share, rising):
    """The next line ahead inside a cell (cell units): cell start, its brick's end ``share``, cell end.

    ``position`` in cell units, ``rising`` 1 where the ray moves to larger positions, else 0.
    """
    cell = np.floor(position).astype(F)
    f = (position - cell).astype(F)
    ahead_up = np.where(f < share, share, F(1)).astype(F)
    ahead_down = np.where(f > share, share, F(0)).astype(F)
    return (cell + (ahead_up * rising + ahead_down * (F(1) - rising))).astype(F)


def trace_bricks(uv, view, *, depth=0.05, tile=(1.0, 1.0), reference=1.0, cell_steps=CELL_STEPS.default,
                 normals=False, **values):
    """Trace the view ray exactly through the Bevel-0 brick height; returns a :class:`pom.Trace`.

    ``depth``, ``tile``, ``reference`` as :func:`pom.trace` (UV units: ``tile = (1, 1)``);
    ``values``: keywords of :func:`brick.brick_field` (``bevel`` must be 0); ``cell_steps``
    stages (see the module docstring). ``Trace.steps`` holds the stages used (int32), ``alpha``
    is 1; ``shadow`` is 1. With ``normals=True`` returns (trace, tangent-space normals (N, 3)),
    see :func:`exact_normal`.
    """
    check_exact(values)
    if not (pom._whole(cell_steps) and CELL_STEPS.min <= cell_steps <= CELL_STEPS.max):
        raise ValueError(f"cell_steps={cell_steps}: allowed is a whole number 1 to {CELL_STEPS.max}")
    depth = pom.check_range("depth", depth, 0.0, pom.MAX_DEPTH, "depth units")
    reference = pom.check_range("reference", reference, 0.0, 1.0, "height")
    p = {**brick_core.DEFAULTS, **values}
    uv0 = np.asarray(uv, F)
    view = np.asarray(view, F)
    ref = F(reference)
    offset = pom.parallax(view, depth, tile)
    walked = walk(uv0, offset, ref, np.ones(len(uv0), F), cell_steps, p)
    hit, stages = walked["hit"], walked["stages"]
    uv_hit = (uv0 + (hit - ref).astype(F)[:, None] * offset).astype(F)
    count = len(uv0)
    trace = pom.Trace(uv=uv_hit, height=hit, depth=((ref - hit) * F(depth)).astype(F), shadow=np.ones(count, F),
                     alpha=np.ones(count, F), steps=stages.astype(np.int32))
    return (trace, exact_normal(walked, offset, depth, p)) if normals else trace


def piece_plane(u, v, p):
    """The plane of the piece at UV (u, v): its height there and its slope per cell (along u, v).

    Returns (height, slope_u, slope_v) float32 (N,): ``height`` the brick top or the mortar level
    (unclamped), slopes in height units per cell of u and of v (0 on mortar).
    """
    one, half = F(1), F(0.5)
    mx, my = brick_core.mortar_shares(p["mortar"], p["bricks_x"], p["bricks_y"], p["equal_joints"])
    bx, by = one - mx, one - my
    fx, fy, _, _, brick_id = brick_core.brick_cells(u, v, p["bricks_x"], p["bricks_y"])
    mask = ((fx < bx) & (fy < by)).astype(F)
    lu = (fx / np.maximum(bx, brick_core.TINY)).astype(F)
    lv = (fy / np.maximum(by, brick_core.TINY)).astype(F)
    r0, tx, ty, _ = brick_core.brick_random(brick_id, p["seed"])
    ramp = (np.abs(tx) * half - tx * (lu - half)) + (np.abs(ty) * half - ty * (lv - half))
    top = (one - F(p["height_variance"]) * r0 - F(p["tilt"]) * half * ramp).astype(F)
    mortar_level = one - F(p["mortar_depth"])
    height = (mortar_level + mask * (top - mortar_level)).astype(F)
    lean = (F(p["tilt"]) * half * mask).astype(F)  # the top rises by tilt/2 · t per unit of local UV
    slope_u = (lean * tx / np.maximum(bx, brick_core.TINY)).astype(F)
    slope_v = (lean * ty / np.maximum(by, brick_core.TINY)).astype(F)
    return height, slope_u, slope_v


def walk(uv0, offset, ref, h_start, cell_steps, p):
    """Walk the ray ``uv(h) = uv0 + (h - ref)·offset`` down from ``h_start`` (N,) to its first hit.

    ``offset`` (N, 2) UV per unit of height; ``p`` all brick keywords. Returns a dict of (N,)
    float32: ``h`` the last boundary reached, ``hit`` the hit height, ``stages`` the stages used
    before the hit, ``slope_u``, ``slope_v`` the hit piece's slopes (height per cell), ``wall_x``,
    ``wall_y`` 1 where the hit is on a side wall met at a head-joint (x) or row (y) line.
    """
    one, zero, half = F(1), F(0), F(0.5)
    cx, cy = F(p["bricks_x"]), F(p["bricks_y"])
    mx, my = brick_core.mortar_shares(p["mortar"], p["bricks_x"], p["bricks_y"], p["equal_joints"])
    bx, by = one - mx, one - my
    whole_x = F(float(np.ceil(cx) == cx))
    pu, pv = offset[:, 0], offset[:, 1]
    rate_x = (pu * cx).astype(F)  # cells of u per unit of height; the ray moves by -rate as h falls
    rate_y = (pv * cy).astype(F)
    rising_x = (rate_x < zero).astype(F)
    rising_y = (rate_y < zero).astype(F)
    nudge_u = ((one - F(2) * rising_x) * F(-NUDGE) / cx * (rate_x != zero)).astype(F)
    nudge_v = ((one - F(2) * rising_y) * F(-NUDGE) / cy * (rate_y != zero)).astype(F)
    speed_x = np.maximum(np.abs(rate_x), F(RATE_MIN)).astype(F)
    speed_y = np.maximum(np.abs(rate_y), F(RATE_MIN)).astype(F)
    last_row = (cy + (one - rising_y) * F(FAR)).astype(F)  # a fractional last row ends at v = 1
    border_x = (cx * rising_x + (rising_x * F(2) - one) * whole_x * F(FAR)).astype(F)  # the tile border, less the shift
    nudge_h = (F(NUDGE) / np.maximum(speed_x, speed_y)).astype(F)
    count = len(np.asarray(h_start))
    state = {"h": np.asarray(h_start, F), **{key: np.zeros(count, F) for key in (
        "hit", "stages", "slope_u", "slope_v", "wall_x", "wall_y", "start_x", "start_y")}, "go": np.ones(count, F)}
    for _ in range(cell_steps):
        h, go = state["h"], state["go"]
        u = (uv0[:, 0] + (h - ref) * pu).astype(F)
        v = (uv0[:, 1] + (h - ref) * pv).astype(F)
        # the row ahead, then the cell ahead in that row (odd rows shifted by half a cell)
        big_y = (_forward(v, nudge_v) * cy).astype(F)
        row = np.floor(big_y).astype(F)
        parity = (row - F(2) * np.floor(row * half)).astype(F)
        big_x = (_forward(u, nudge_u) * cx + parity * half).astype(F)
        line_y = np.minimum(_line_ahead(big_y, by, rising_y), last_row).astype(F)
        line_x = _line_ahead(big_x, bx, rising_x)
        border = (parity * half + border_x).astype(F)
        line_x = (rising_x * np.minimum(line_x, border) + (one - rising_x) * np.maximum(line_x, border)).astype(F)
        drop_y = ((np.abs(line_y - big_y) + F(NUDGE)) / speed_y).astype(F)
        drop_x = ((np.abs(line_x - big_x) + F(NUDGE)) / speed_x).astype(F)
        h_next = np.maximum(h - np.minimum(drop_x, drop_y), zero).astype(F)
        # the piece between the two boundaries, and the ray against its plane
        h_mid = ((h + h_next) * half).astype(F)
        top, slope_u, slope_v = piece_plane((uv0[:, 0] + (h_mid - ref) * pu).astype(F),
                                            (uv0[:, 1] + (h_mid - ref) * pv).astype(F), p)
        rise = (slope_u * rate_x + slope_v * rate_y).astype(F)  # plane height per unit of ray height
        above_start = (h - (top + (h - h_mid) * rise)).astype(F)
        above_end = (h_next - (top + (h_next - h_mid) * rise)).astype(F)
        wall = (above_start <= zero).astype(F)
        bottom = (h_next <= zero).astype(F)
        lands = np.maximum((above_end <= zero).astype(F), bottom)
        # the root; 1 where the ray stays above a plane that falls faster than it (a - b ≤ 0, the
        # clamped denominator) and so ends on the bottom
        t = np.clip(above_start / np.maximum(above_start - above_end, F(pom.DENOM_MIN)), zero, one).astype(F)
        inside = np.minimum(nudge_h, (h - h_next) * half).astype(F)
        found = (wall * (h - inside) + (one - wall) * (h - t * (h - h_next))).astype(F)
        done = (go * np.maximum(wall, lands)).astype(F)
        start_x = (drop_x < drop_y).astype(F)  # the next stage starts on a head-joint line (else a row line)
        state = {"h": (go * (h_next - h) + h).astype(F), "hit": (state["hit"] + done * found).astype(F),
                 "go": (go - done).astype(F), "stages": (state["stages"] + go).astype(F),
                 "slope_u": (state["slope_u"] + done * slope_u).astype(F),
                 "slope_v": (state["slope_v"] + done * slope_v).astype(F),
                 "wall_x": (state["wall_x"] + done * wall * state["start_x"]).astype(F),
                 "wall_y": (state["wall_y"] + done * wall * state["start_y"]).astype(F),
                 "start_x": start_x, "start_y": (one - start_x).astype(F)}
    state["hit"] = (state["hit"] + state["go"] * state["h"]).astype(F)  # the stages ran out: the last boundary
    return state


def exact_normal(state, offset, depth, p):
    """Tangent-space unit normals (N, 3) at the hits of :func:`walk` (UV depth units).

    On a top or the mortar the piece's plane, ``(-depth·slope_u·Bricks X, -depth·slope_v·Bricks Y, 1)``
    normalised; on a side wall the wall's horizontal normal, facing the incoming ray.
    """
    one = F(1)
    rising_x = (offset[:, 0] < 0).astype(F)
    rising_y = (offset[:, 1] < 0).astype(F)
    on_wall = np.maximum(state["wall_x"], state["wall_y"])
    plane = (one - on_wall).astype(F)
    nx = (state["wall_x"] * (one - F(2) * rising_x) - plane * F(depth) * state["slope_u"] * F(p["bricks_x"])).astype(F)
    ny = (state["wall_y"] * (one - F(2) * rising_y) - plane * F(depth) * state["slope_v"] * F(p["bricks_y"])).astype(F)
    normal = np.stack([nx, ny, plane], -1)
    return (normal / np.sqrt((normal * normal).sum(-1))[:, None]).astype(F)
