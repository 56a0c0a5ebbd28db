# SPDX-License-Identifier: GPL-3.0-or-later
"""The exact brick tracer node group (Bevel 0): ``addon/core/brick_trace.py`` as nodes.

Interface as the POM tracer's (``node_groups/pom.py``): (UV, Depth, Reference, the brick's
parameters[, Light Direction, Shadow Sharpness]) → (UV, Height, Depth, Normal, Shadow, Alpha,
Cell Steps), so the brick wall swaps one for the other. ``cell_steps`` stages, one shared stage
group (``Graph.repeat``); each stage is ``brick_trace.walk``'s loop body, operation by
operation. The normal is the hit piece's own (``brick_trace.exact_normal``: its plane, or the
side wall met), so no neighbour heights are read; the soft self-shadow reads the brick height
group towards the light, as the POM tracer's does.
"""

from ..addon import compat
from ..addon.core import brick as brick_core
from ..addon.core import brick_trace as core
from ..addon.core import pom as pom_core
from . import pom
from .brick import cells, cells_of_tile, mortar_shares, random_slopes, slope_noise
from .graph import REPEAT_ZONE_OPTION, Graph, Technique, add_param
from .idioms import select

STAGE_GROUP_NAME = "Bumpkit Brick Trace Stage"
TRACED = core.TRACED
TECHNIQUE = Technique("brick_trace", "Bumpkit Brick Trace", version=9, parameters=TRACED)
SHORTCUT_STOPS = (0, 1)  # stops that test the first or the second piece at once (_entry_piece), before any stage
QUICK_GO = "Quick 0"  # stop 0's quick test (_entry_piece): Cycles' tree asks it before "Go 0"
# a shortcut's hit less than this below the height it starts from is left to the stages: a plane
# met right there, or one the ray runs along (closing 0, which Cycles' division turns into fall 0)
START_FALL = 1e-30


def _forward(g, coordinate, nudge):
    q = coordinate + nudge
    return q - g.floor(q)


def _line_ahead(g, position, share, rising):
    cell = g.floor(position)
    f = position - cell
    ahead_up = select(g, g.less(f, share), share, 1.0)
    ahead_down = select(g, g.greater(f, share), share, 0.0)
    return cell + (ahead_up * rising + ahead_down * (1.0 - rising))


def _piece_plane(g, u, v, b):
    """``core.piece_plane``: the piece's height at (u, v) and its slopes per cell along u and v."""
    fx, fy, brick_id = cells(g, u, v, b["cx"], b["cy"])
    mask = g.less(fx, b["bx"]) * g.less(fy, b["by"])
    lu = fx / b["bx_safe"]
    lv = fy / b["by_safe"]
    r0, tx, ty = random_slopes(g, brick_id, b["seed"])
    ramp = (g.abs(tx) * 0.5 - tx * (lu - 0.5)) + (g.abs(ty) * 0.5 - ty * (lv - 0.5))
    top = 1.0 - b["hv"] * r0 - b["half_tilt"] * ramp
    height = b["mortar_level"] + mask * (top - b["mortar_level"])
    lean = b["half_tilt"] * mask
    return height, lean * tx / b["bx_safe"], lean * ty / b["by_safe"]


def _piece_exit(g, h, b):
    """Where the ray at height ``h`` leaves the piece it is in (``core.walk``'s next line):
    the height there (at least 0) and the drops in height to the next line along u and v."""
    uv = g.vmath("MULTIPLY_ADD", b["p"], h - b["ref"], b["uv0"])
    big_y = _forward(g, uv.y, b["nudge_v"]) * b["cy"]
    row = g.floor(big_y)
    parity = row - g.floor(row * 0.5) * 2.0
    big_x = _forward(g, uv.x, b["nudge_u"]) * b["cx"] + parity * 0.5
    line_y = g.min(_line_ahead(g, big_y, b["by"], b["rising_y"]), b["last_row"])
    line_x = _line_ahead(g, big_x, b["bx"], b["rising_x"])
    border = parity * 0.5 + b["border_x"]
    line_x = b["rising_x"] * g.min(line_x, border) + b["falling_x"] * g.max(line_x, border)
    drop_y = (g.abs(line_y - big_y) + core.NUDGE) / b["speed_y"]
    drop_x = (g.abs(line_x - big_x) + core.NUDGE) / b["speed_x"]
    h_next = g.max(h - g.min(drop_x, drop_y), 0.0)
    return h_next, drop_x, drop_y


def _stage(g, state, b):
    """One cell stage (``core.walk``'s loop body): to the next line, against the piece's plane."""
    h, go = state["h"], state["go"]
    h_next, drop_x, drop_y = _piece_exit(g, h, b)
    h_mid = (h + h_next) * 0.5
    mid = g.vmath("MULTIPLY_ADD", b["p"], h_mid - b["ref"], b["uv0"])
    top, slope_u, slope_v = _piece_plane(g, mid.x, mid.y, b)
    rise = slope_u * b["rate_x"] + slope_v * b["rate_y"]
    above_start = h - (top + (h - h_mid) * rise)
    above_end = h_next - (top + (h_next - h_mid) * rise)
    wall = 1.0 - g.greater(above_start, 0.0)  # ≤ 0
    bottom = 1.0 - g.greater(h_next, 0.0)
    lands = g.max(1.0 - g.greater(above_end, 0.0), bottom)
    t = g.clamp(above_start / g.max(above_start - above_end, pom_core.DENOM_MIN))
    inside = g.min(b["nudge_h"], (h - h_next) * 0.5)
    found = wall * (h - inside) + (1.0 - wall) * (h - t * (h - h_next))
    done = go * g.max(wall, lands)
    start_x = g.less(drop_x, drop_y)
    return {"h": go * (h_next - h) + h, "hit": state["hit"] + done * found, "go": go - done,
            "stages": state["stages"] + go, "slope_u": state["slope_u"] + done * slope_u,
            "slope_v": state["slope_v"] + done * slope_v,
            "wall_x": state["wall_x"] + done * wall * state["start_x"],
            "wall_y": state["wall_y"] + done * wall * state["start_y"],
            "start_x": start_x, "start_y": 1.0 - start_x}


def _entry_piece(g, b, whole, low_planes, second=False):
    """The shortcut before the stages: where the ray meets the plane of the piece it enters
    (classified ahead of the entry as a stage does), kept where the ray reaches it inside that
    same piece — what the first stage finds, up to float rounding. Returns "go" 0 there (1
    elsewhere: a ray that leaves the piece first, rises with a plane steeper than itself or
    reaches the bottom out of the piece, and the stages decide), "quick" (0 only where a quick
    test already shows the hit in the piece; "go" is 0 there too unless the ray ends on the
    bottom), the hit height, the piece's brick id and mask (so the brick is shaded without
    classifying the hit again) and the hit's world normal (not normalised: the Principled BSDF it
    feeds normalises it).
    ``second``: besides, the same for the piece after it (:func:`_second_piece`), keys ending in " 1".

    Lean for Cycles, where every pixel runs it: the piece is classified once and the quick test
    needs no plane: the ray at the piece's lowest height (the mortar's, or the lowest a brick top
    can reach, at least the bottom) still inside the piece's rectangle has met the plane in it,
    since it started above (the tops are at most 1). Only the rays it leaves (a few in a hundred
    at the sidebar's defaults) need "go", where the ray meets the plane ``K + slope·(cell
    position)``, tested against the piece's rectangle in the piece's own units; both tests take
    both axes and the height in one vector. ``whole`` (the built counts are whole numbers, per
    axis) leaves out the tile border a fractional count cuts its last cell at, and
    ``low_planes`` (Height Variance + Tilt > 1: a brick top can reach height 0) clamps the hit at
    the bottom: a ray that reaches height 0 inside the piece ends there, on the same piece. A
    plane met right at the entry is left to the stages (:data:`START_FALL`)."""
    first = _piece_ahead(g, b, None, whole, low_planes)
    hit = first["hit"]
    if low_planes:  # the bottom where the plane lies below it or the ray never closes on it
        hit = g.max(hit, 0.0) * g.greater(first["closing"], 0.0)
    state = {"hit": hit, "go": first["miss"], "quick": first["quick"], "id": first["id"], "mask": first["mask"],
             "normal": _plane_normal(g, b, first, 0.0)}
    if second:
        state |= {f"{key} 1": value for key, value in _second_piece(g, b, first, whole, low_planes).items()}
    return state


def _second_piece(g, b, first, whole, low_planes):
    """The shortcut after a miss of :func:`_entry_piece`: where the first stage leaves the entry
    piece (:func:`_entry_exit`) the ray enters the next piece, classified there once; kept ("go" 0)
    where the ray left the entry piece above its plane and above the bottom (else the stages
    decide) and meets the next piece: on its side wall where the piece's plane lies at or above
    the ray there (the hit the stage's nudge inside, the wall's normal), else on its plane inside
    its rectangle as :func:`_entry_piece` tests it — what the second stage finds."""
    if all(whole):  # the entry piece is the entry's own (_piece_ahead): a sliver is left to the stages
        h_exit, drop_x, drop_y, sliver = _entry_exit(g, b, first)
    else:
        (h_exit, drop_x, drop_y), sliver = _piece_exit(g, 1.0, b), 0.0
    above_first = g.math("MULTIPLY_ADD", h_exit - 1.0, first["closing"], -first["below"])  # ray − plane at the exit
    left = g.greater(above_first, 0.0) * g.greater(h_exit, 0.0) * g.less(first["below"], 0.0)
    if not isinstance(sliver, float):
        left = left * (1.0 - sliver)
    h_entered = (h_exit - 1.0) + 1.0  # the stage's next height, rounded as the stages' state is
    piece = _piece_ahead(g, b, h_entered, whole, low_planes)
    wall = 1.0 - g.less(piece["gap"], 0.0)  # the plane at or above the ray where it enters
    along_x = g.less(drop_x, drop_y) * wall  # the side wall crossed along u (else along v)
    # the wall hit a nudge inside (the stage's, but for a piece shorter than two nudges along the ray)
    hit = select(g, wall, h_entered - b["nudge_h"], piece["hit"])
    found = left * g.max(wall, 1.0 - piece["miss"])
    return {"hit": hit, "go": 1.0 - found, "id": piece["id"], "mask": piece["mask"],
            "normal": _plane_normal(g, b, piece, wall, along_x)}


def _entry_exit(g, b, first):
    """:func:`_piece_exit` from the entry (height 1) with whole counts, read from the entry
    piece's classification (``first``: its position in the cell and its rectangle's flags): the
    next line ahead per axis is the rectangle's side the ray runs to, so the distance to it is
    taken in the cell's own units (the stage takes it from the tile's: the same up to rounding);
    besides, "sliver": 1 where a line lies less than a nudge ahead."""
    rising = g.combine(b["rising_x"], b["rising_y"], 0.0)
    brick_share = g.combine(b["bx"], b["by"], 0.0)
    # the side ahead: rising (towards larger positions) the brick's end or the cell's, falling its start or the brick's end
    towards = g.vmath("MULTIPLY_ADD", rising, brick_share * 2.0 - 1.0, 0.0 - brick_share)
    start = g.vmath("MULTIPLY_ADD", rising, 1.0 - brick_share, brick_share)
    ahead = g.vmath("MULTIPLY_ADD", first["brick"], towards, start)
    distance = g.vmath("ABSOLUTE", ahead - first["cell"])  # from the entry (the stage: a nudge ahead, plus the nudge)
    drop_x, drop_y, _ = g.separate(distance / g.combine(b["speed_x"], b["speed_y"], 1.0))
    # an entry within a nudge before a line: the stage's nudged point lies past it, in the next
    # piece, which it takes for the whole first stage (the sliver before the line included)
    across_x, across_y, _ = g.separate(distance)
    sliver = g.less(g.min(across_x, across_y), core.NUDGE)
    return g.max(1.0 - g.min(drop_x, drop_y), 0.0), drop_x, drop_y, sliver


def _plane_normal(g, b, piece, wall, along_x=0.0):
    """The world normal of ``piece``'s plane, or where ``wall`` is 1 of its side wall facing the
    ray (crossed along u where ``along_x``, else along v): ``core.exact_normal``."""
    t, b_, n = b["t"], b["b"], b["n"]
    if isinstance(wall, float):  # the plane (stop 0's: not normalised, the Principled BSDF normalises it)
        tilt = g.vmath("MULTIPLY_ADD", t, piece["tilt_u"], g.scale(b_, piece["tilt_v"]))
        return g.vmath("MULTIPLY_ADD", tilt, piece["mask"], n)  # the mortar's is n itself
    plane = 1.0 - wall
    sign_x, sign_y, _ = g.separate(b["signs"])  # the ray's direction along u and v: the wall faces back
    along_y = wall - along_x
    across_u = g.math("MULTIPLY_ADD", piece["slope_u"] * plane, -b["depth"] * b["cx"], along_x * sign_x)
    across_v = g.math("MULTIPLY_ADD", piece["slope_v"] * plane, -b["depth"] * b["cy"], along_y * sign_y)
    tilted = g.vmath("MULTIPLY_ADD", t, across_u, g.scale(n, plane))
    return g.normalize(g.vmath("MULTIPLY_ADD", b_, across_v, tilted))


def _piece_ahead(g, b, h_in, whole, low_planes):
    """The piece ahead of the ray at height ``h_in`` (None: the entry, height 1), classified once,
    and the ray against its plane: its cell's id and mask, slopes, "below" (the plane's height
    less 1 at the ray's position there), "gap" (the plane less the ray there), "closing" (ray
    minus plane per unit of height), the hit height and "miss": 0 where that hit lies inside the
    piece's rectangle below ``h_in`` (the ray closing on the plane), else 1 (see
    :func:`_entry_piece`); at the entry besides "quick" (the quick test), "tilt_u", "tilt_v" (a
    brick's normal in the tangent frame: its slopes times −Depth · the cell counts, before the
    mask), "cell" (the classified point's position in the cell) and "brick" (its rectangle's flags).
    ``b["rates"]`` holds 1 in z, the height lane of the rectangle tests."""
    itself = h_in is None and all(whole)  # the entry itself, not the point a nudge ahead
    if h_in is None:  # Cycles folds the ray's offset away at the default Reference 1
        entry = g.scale(b["p"], 1.0 - b["ref"]) + b["uv0"]
    else:
        entry = g.vmath("MULTIPLY_ADD", b["p"], h_in - b["ref"], b["uv0"])
    if itself:  # wrapped as the brick group wraps the surface UV; the tests keep a nudge's margin instead
        ahead = g.vmath("FRACTION", entry)
    else:  # _forward (the nudge: the sign of the cell rate times a constant, exact), then the cells' own wrap
        ahead = g.vmath("FRACTION", g.vmath("FRACTION", g.vmath("MULTIPLY_ADD", b["signs"], b["nudge_step"], entry)))
    big_x, big_y, _ = g.separate(ahead * b["cell_size"])
    fx, fy, brick_id, row, parity, column = cells_of_tile(g, big_x, big_y, b["cx"], cycles_only=True)
    in_x, in_y = g.less(fx, b["bx"]), g.less(fy, b["by"])
    mask = in_x * in_y
    # the noise's colour only: its x is the value the spec reads (White Noise hashes both alike)
    _, a = slope_noise(g, brick_id, b["seed"])
    r0, a_u, a_v = g.separate(a)
    # the brick top over the cell: K + lean·(fx, fy), lean = tilt·Tilt/2 per brick width with tilt
    # = 2a - 1 (core.piece_plane's ramp: |t|/2 + t/2 = max(t, 0), and Tilt/2·max(t, 0) = max(lean, 0)·width)
    per_u, per_v = b["half_tilt"] / b["bx_safe"], b["half_tilt"] / b["by_safe"]
    lean_u, lean_v = g.math("MULTIPLY_ADD", a_u, per_u * 2.0, -per_u), g.math("MULTIPLY_ADD", a_v, per_v * 2.0, -per_v)
    slope_u, slope_v = mask * lean_u, mask * lean_v
    # the hit in the piece's own units, (land − low) / width per axis (the rectangle [0, bx) or
    # [bx, 1) across, [0, by) or [by, 1) up, at the entry a nudge narrower on each side), and
    # −fall / 2: inside the piece and below h_in (by less than 2: a hit past the bottom is the
    # bottom's, on the same piece) where all three lie in [0, 1), i.e. their floors are 0
    # (vectors: fewer nodes)
    brick = g.combine(in_x, in_y, 0.0)
    margin = core.NUDGE if itself else 0.0
    per_width, offset = _piece_units(g, b, brick, margin)

    def misses(land):  # 0 where ``land`` (x, y in the cell's units, the fall in z) lies in the piece
        rest = g.vmath("FLOOR", g.vmath("MULTIPLY_ADD", land, per_width, offset))
        miss = g.min(g.dot(rest, rest), 1.0)  # the floors are whole numbers
        if not whole[0]:  # the tile border cuts the last cell (core.walk's border_x, in the cell's units), ahead
            border = g.math("MULTIPLY_ADD", parity, 0.5, b["border_x"]) - column
            if margin:
                border = border + g.math("MULTIPLY_ADD", b["rising_x"], -2.0 * margin, margin)
            land_x, _, _ = g.separate(land)
            miss = g.max(miss, select(g, b["rising_x"], g.greater(land_x, border), g.less(land_x, border)))
        if not whole[1]:  # a fractional last row ends at v = 1
            _, land_y, _ = g.separate(land)
            miss = g.max(miss, g.greater(land_y, b["last_row"] - row - margin))
        return miss

    piece = {"id": brick_id, "mask": mask, "slope_u": slope_u, "slope_v": slope_v}
    if h_in is None:
        # the quick test: the ray at the piece's lowest height, the mortar's or the lowest brick
        # top (at least 0)
        lowest_top = g.max(-(b["hv"] + b["half_tilt"] * 2.0), -1.0)
        low = g.math("MULTIPLY_ADD", mask, lowest_top + b["mortar_depth"], -b["mortar_depth"])
        piece["cell"], piece["brick"] = g.combine(fx, fy, 0.0), brick
        piece["quick"] = misses(g.vmath("MULTIPLY_ADD", low, b["rates"], piece["cell"]))
        # a brick's normal tilts (its slopes times −Depth · the cell counts), from the noise at once
        scale_u, scale_v = -b["depth"] * b["cx"], -b["depth"] * b["cy"]
        piece["tilt_u"] = g.math("MULTIPLY_ADD", a_u, per_u * (2.0 * scale_u), -per_u * scale_u)
        piece["tilt_v"] = g.math("MULTIPLY_ADD", a_v, per_v * (2.0 * scale_v), -per_v * scale_v)
    if itself:
        at_x, at_y = fx, fy
    else:
        sign_x, sign_y, _ = g.separate(b["signs"])
        at_x = g.math("MULTIPLY_ADD", sign_x, core.NUDGE, fx)  # the ray's position in cell units (fx less the nudge)
        at_y = g.math("MULTIPLY_ADD", sign_y, core.NUDGE, fy)
    # the plane's height less 1 there: slope·at − max(slope, 0)·(bx, by) − Height Variance·r0 on a
    # brick (mask·max(lean, 0) = max(slope, 0)), −Mortar Depth on the mortar
    lift = g.math("MULTIPLY_ADD", mask, g.math("MULTIPLY_ADD", r0, -b["hv"], b["mortar_depth"]), -b["mortar_depth"])
    below = g.math("MULTIPLY_ADD", slope_v, at_y, g.math("MULTIPLY_ADD", g.max(slope_v, 0.0), -b["by_safe"], lift))
    below = g.math("MULTIPLY_ADD", slope_u, at_x, g.math("MULTIPLY_ADD", g.max(slope_u, 0.0), -b["bx_safe"], below))
    gap = below if h_in is None else below + (1.0 - h_in)
    closing = 1.0 - g.math("MULTIPLY_ADD", slope_u, b["rate_x"], slope_v * b["rate_y"])  # ray minus plane per unit of h
    fall = gap / closing  # the hit height less h_in; a hit only where closing > 0 (then fall ≤ 0)
    at = piece["cell"] if itself else g.combine(at_x, at_y, 0.0)
    miss = misses(g.vmath("MULTIPLY_ADD", fall, b["rates"], at))  # (land_x, land_y, fall)
    hit = (1.0 if h_in is None else h_in) + fall
    if low_planes and h_in is not None:  # a hit at or below height 0 is the bottom's (from the entry: clamped)
        miss = g.max(miss, 1.0 - g.greater(hit, 0.0))
    return piece | {"hit": hit, "miss": miss, "below": below, "gap": gap, "closing": closing}


def _piece_units(g, b, brick, margin):
    """The Multiply Add that takes a point of the cell (x, y in its units, the fall in z) to the
    piece's own units: (per width, offset) for the piece of ``brick`` (its flags (in_x, in_y, 0)),
    its rectangle ``margin`` cells narrower on each side, so that a point lies in it where the
    floors of x and y are 0; the z lane gives −fall / 2 less :data:`START_FALL`. A side too narrow
    for the margins never holds a point. Constants all (Cycles folds them), but for ``brick``."""
    if not margin:  # the whole rectangle: a mortar of no width holds no piece (Cycles divides by 0 as 0)
        per_mortar_x, per_mortar_y = 1.0 / (1.0 - b["bx"]), 1.0 / (1.0 - b["by"])
        per_width = g.vmath("MULTIPLY_ADD", brick, g.combine(1.0 / b["bx_safe"] - per_mortar_x,
                                                             1.0 / b["by_safe"] - per_mortar_y, 0.0),
                            g.combine(per_mortar_x, per_mortar_y, -0.5))
        offset = g.vmath("MULTIPLY_ADD", brick, g.combine(b["bx"] * per_mortar_x, b["by"] * per_mortar_y, 0.0),
                         g.combine(-b["bx"] * per_mortar_x, -b["by"] * per_mortar_y, -START_FALL))
        return per_width, offset
    lanes = []
    for share in (b["bx"], b["by"]):
        width = {}
        for key, low, span in (("brick", margin, share - 2.0 * margin), ("mortar", share + margin,
                                                                         1.0 - share - 2.0 * margin)):
            fits = g.greater(span, 0.0)
            per = fits / span  # 0 where it does not fit (Cycles divides by 0 as 0)
            width[key] = (per, g.math("MULTIPLY_ADD", per, -low, fits - 1.0))  # −1 where it does not fit
        lanes.append(width)
    per_width = g.vmath("MULTIPLY_ADD", brick, g.combine(*(w["brick"][0] - w["mortar"][0] for w in lanes), 0.0),
                        g.combine(*(w["mortar"][0] for w in lanes), -0.5))
    offset = g.vmath("MULTIPLY_ADD", brick, g.combine(*(w["brick"][1] - w["mortar"][1] for w in lanes), 0.0),
                     g.combine(*(w["mortar"][1] for w in lanes), -START_FALL))
    return per_width, offset


def _cycles_bitangent(g, n, t, uv_map):
    """The bitangent of ``uv_map`` as ``pom._tangent_frame`` makes it, ``sign · N × T``, with the sign from its
    attribute "tangent_sign" (interpolated: ±1 within 2e-7) and the frame's N and T: a third of
    the sign probe's instructions. Cycles only (EEVEE has no such attribute): the shortcuts,
    which only Cycles' early-out tree reads, use it."""
    name = "tangent_sign" if uv_map == "" else f"{uv_map}.tangent_sign"
    sign = g.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=name, label="Tangent Sign")
    return g.scale(g.cross(n, t), g.out(sign, "Fac"))


def _exact_normal(g, walked, p, depth, cx, cy, frame):
    """``core.exact_normal`` in world space: the hit piece's plane, or the side wall met."""
    t, b, n = frame
    rising_x, rising_y = g.less(p.x, 0.0), g.less(p.y, 0.0)
    plane = 1.0 - g.max(walked["wall_x"], walked["wall_y"])
    nx = walked["wall_x"] * (1.0 - rising_x * 2.0) - plane * depth * walked["slope_u"] * cx
    ny = walked["wall_y"] * (1.0 - rising_y * 2.0) - plane * depth * walked["slope_v"] * cy
    return g.normalize(g.scale(t, nx) + g.scale(b, ny) + g.scale(n, plane))


def _parallax(g, view, t, b, n, depth):
    """``pom._parallax`` of the tangent-space view, read from the dot products with the frame."""
    z = g.max(g.dot(view, n), pom_core.Z_MIN)
    return g.scale(g.combine(g.dot(view, t), g.dot(view, b), 0.0), depth / z)  # one node for both products


def _ray_preamble(g, p, cx, cy, cell_size, nudge_step, whole_x, height_lane=False):
    """Per ray (``core.walk``'s preamble): the cell rates and the directions the walk needs;
    ``height_lane``: the rates hold 1 in z (the shortcuts' rectangle tests read the fall there)."""
    rates = g.vmath("MULTIPLY_ADD", p, cell_size, (0.0, 0.0, 1.0)) if height_lane else p * cell_size
    rate_x, rate_y, _ = g.separate(rates)
    rising_x, rising_y = g.less(rate_x, 0.0), g.less(rate_y, 0.0)
    # the nudge ahead along the ray, ±NUDGE cells where the ray moves along the axis (core.walk's
    # nudge_u · Bricks X), in cell units and in UV units
    signs = g.vmath("SIGN", rates) if compat.vector_math_sign() else \
        g.combine(g.math("SIGN", rate_x), g.math("SIGN", rate_y), 0.0)  # rates.z is 0
    nudge_u, nudge_v, _ = g.separate(signs * nudge_step)
    speed_x = g.max(g.abs(rate_x), core.RATE_MIN)
    speed_y = g.max(g.abs(rate_y), core.RATE_MIN)
    return {"p": p, "rates": rates, "signs": signs, "rate_x": rate_x, "rate_y": rate_y, "rising_x": rising_x,
            "falling_x": 1.0 - rising_x, "rising_y": rising_y, "nudge_u": nudge_u, "nudge_v": nudge_v,
            "speed_x": speed_x, "speed_y": speed_y, "nudge_h": core.NUDGE / g.max(speed_x, speed_y),
            "last_row": cy + (1.0 - rising_y) * core.FAR,
            "border_x": cx * rising_x + (rising_x * 2.0 - 1.0) * whole_x * core.FAR}


def build(tree, height, *, cell_steps=core.CELL_STEPS.default, shadow_steps=0, uv_map="UVMap", values=None,
          stops=(), repeat_zone=False):
    """Fill ``tree`` with the exact tracer of the brick ``values`` (brick keywords; Bevel 0);
    ``height``: the brick's height group (the soft self-shadow reads it).

    ``stops`` (rising stage numbers below ``cell_steps``): besides the outputs after the last
    stage, the hit as it stands after each stage k of ``stops``: "Go k" (1 while the ray has not
    hit), "UV k", "Normal k" and, with ``shadow_steps``, "Shadow k", so that a shader can stop
    reading stages once the ray has hit (EEVEE and Cycles drop the nodes of unused outputs);
    stops 0 and 1 are the shortcuts of :func:`_entry_piece` (the hit in the first or the second
    piece, before any stage), with "ID k" and "Mask k" of the hit piece besides. ``repeat_zone``
    (Blender 5.0+): the self-shadow samples as a Repeat Zone (``pom.zone_shadows``)."""
    core.check_exact(values or {})
    p_all = {**brick_core.DEFAULTS, **(values or {})}
    from .graph import add_socket

    add_socket(tree, "UV", "INPUT", "NodeSocketVector", description="surface UV of the chosen UV map")
    for param in (pom_core.DEPTH, pom_core.REFERENCE):
        add_param(tree, param)
    for param in TRACED:
        add_param(tree, param).default_value = p_all[param.keyword]
    if shadow_steps:
        add_socket(tree, "Light Direction", "INPUT", "NodeSocketVector", default=(0.0, 0.0, 1.0),
                   description="world-space direction towards the light")
        add_param(tree, pom_core.SHARPNESS)
    outputs = (("UV", "NodeSocketVector", "traced UV"),
               ("Height", "NodeSocketFloat", "ray height at the hit (1 top, 0 deepest)"),
               ("Depth", "NodeSocketFloat", "depth of the hit below the mesh surface"),
               ("Normal", "NodeSocketVector", "world-space normal at the hit"),
               ("Shadow", "NodeSocketFloat", "1 lit, 0 in the relief's shadow"),
               ("Alpha", "NodeSocketFloat", "always 1 (the brick tiles)"),
               ("Cell Steps", "NodeSocketFloat", "stages used before the hit"))
    check_stops(stops, cell_steps)
    outputs += tuple((name, kind, f"{description} after stage {k}") for k in stops
                     for name, kind, description in _stop_outputs(k, shadow_steps))
    for name, kind, description in outputs:
        add_socket(tree, name, "OUTPUT", kind, description=description)

    g = Graph(tree)
    if pom.check_repeat_zone(repeat_zone):
        pom.zone_shadows(g)
    uv0, depth, ref = g.input("UV"), g.input(pom_core.DEPTH.name), g.input(pom_core.REFERENCE.name)
    t, b_, n, view = pom._tangent_frame(g, uv_map)  # the frame POM and EEVEE share
    p = _parallax(g, view, t, b_, n, depth)
    cx, cy = g.input("Bricks X"), g.input("Bricks Y")
    mx, bx, by = mortar_shares(g, g.input("Mortar"), g.input("Equal Joints"), cx, cy)
    cell_size = g.combine(cx, cy, 0.0)
    nudge_step = -core.NUDGE / cell_size  # a constant vector
    whole_x = g.math("COMPARE", g.math("CEIL", cx), cx, 0.0)
    shared = {"ref": ref, "uv0": uv0, "cx": cx, "cy": cy, "bx": bx, "by": by,
              "seed": g.input("Seed"), "hv": g.input("Height Variance"), "half_tilt": g.input("Tilt") * 0.5,
              "mortar_level": 1.0 - g.input("Mortar Depth"), "bx_safe": g.max(bx, brick_core.TINY),
              "by_safe": g.max(by, brick_core.TINY)}
    ray = _ray_preamble(g, p, cx, cy, cell_size, nudge_step, whole_x)
    shared |= {key: ray[key] for key in ray if key not in ("rates", "signs")}
    start = {key: 0.0 for key in ("hit", "stages", "slope_u", "slope_v", "wall_x", "wall_y", "start_x",
                                  "start_y")} | {"h": 1.0, "go": 1.0}
    reads = pom._Reads(g, height, False, p, ref, uv0)
    frame = (t, b_, n)

    def finish(walked, grouped=False):  # the hit after the stages so far (the last boundary while the ray goes on)
        hit = walked["hit"] + walked["go"] * walked["h"]
        uv_hit = g.vmath("MULTIPLY_ADD", p, hit - ref, uv0)
        shadow = pom._self_shadow(g, reads, frame, depth, None, uv_hit, hit, shadow_steps) if shadow_steps else 1.0
        if not grouped:
            return hit, uv_hit, shadow, _exact_normal(g, walked, p, depth, cx, cy, frame)
        # a stop's normal: one group for all stops, so the tracer group stays small to build
        inputs = {key: walked[key] for key in ("wall_x", "wall_y", "slope_u", "slope_v")} | {
            "p": p, "depth": depth, "cx": cx, "cy": cy, "t": t, "b": b_, "n": n}
        normal = g.call(f"{STAGE_GROUP_NAME} Normal", {}, lambda sg, v: {"normal": _exact_normal(
            sg, v, v["p"], v["depth"], v["cx"], v["cy"], (v["t"], v["b"], v["n"]))}, inputs)["normal"]
        return hit, uv_hit, shadow, normal

    shortcut_stops = [k for k in stops if k in SHORTCUT_STOPS]  # stops are below the cell steps
    if shortcut_stops:  # the lean shortcuts, before any stage: one group for both pieces
        whole = [float(p_all[key]).is_integer() for key in ("bricks_x", "bricks_y")]
        low_planes = p_all["height_variance"] + p_all["tilt"] > 1.0
        second = 1 in shortcut_stops
        # the frame every pixel runs in Cycles: its bitangent without the Normal Map node (the
        # stages keep the frame EEVEE shares; the two are equal up to float rounding)
        b_cycles = _cycles_bitangent(g, n, t, uv_map)
        fast = _ray_preamble(g, _parallax(g, view, t, b_cycles, n, depth), cx, cy, cell_size, nudge_step, whole_x,
                             height_lane=True)
        entry_inputs = {**shared, **fast, "nudge_step": nudge_step, "cell_size": cell_size,
                        "mortar_depth": g.input("Mortar Depth"), "t": t, "b": b_cycles, "n": n, "depth": depth}
        shortcuts = g.call(f"{STAGE_GROUP_NAME} Entry", {"whole": whole, "low_planes": low_planes,
                                                         **({"second": True} if second else {})},
                           lambda sg, v: _entry_piece(sg, v, whole, low_planes, second), entry_inputs)
    walked, done = start, 0
    for k in (*stops, cell_steps):  # the stages up to each stop, and the hit as it stands there
        if k in shortcut_stops:
            keys = ("hit", "go", "id", "mask", "normal", *(("quick",) if k == 0 else ()))
            state = {key: shortcuts[key + ("" if k == 0 else f" {k}")] for key in keys}
            uv_hit = g.vmath("MULTIPLY_ADD", fast["p"], state["hit"] - ref, uv0)
            shadow = (pom._self_shadow(g, reads, frame, depth, None, uv_hit, state["hit"], shadow_steps)
                      if shadow_steps else 1.0)
            values = {f"UV {k}": uv_hit, f"Normal {k}": state["normal"], f"Shadow {k}": shadow,
                      f"Go {k}": state["go"], f"ID {k}": state["id"], f"Mask {k}": state["mask"]}
            if k == 0:
                values[QUICK_GO] = state["quick"]
        else:
            walked = g.repeat(k - done, STAGE_GROUP_NAME, {}, _stage, state={key: walked[key] for key in start},
                              shared=shared)
            done = k
            if k == cell_steps:  # the last: the outputs after every stage, below
                break
            _, uv_hit, shadow, normal = finish(walked, grouped=True)
            values = {f"UV {k}": uv_hit, f"Normal {k}": normal, f"Shadow {k}": shadow, f"Go {k}": walked["go"]}
        for output, _, _ in _stop_outputs(k, shadow_steps):
            g.output(output, values[output])
    hit, uv_hit, shadow, normal = finish(walked)
    g.output("UV", uv_hit)
    g.output("Height", hit)
    g.output("Depth", (ref - hit) * depth)
    g.output("Alpha", 1.0)
    g.output("Cell Steps", walked["stages"])
    g.output("Shadow", shadow)
    g.output("Normal", normal)
    return tree


def check_stops(stops, cell_steps):
    """Refuse ``stops`` that are not rising whole numbers from 0 to below ``cell_steps``."""
    pom.check_rising_stops(stops, 0, cell_steps, "the cell steps")


def _stop_outputs(k, shadow_steps):
    """The outputs after stage ``k`` of ``stops``: (name, socket type, description)."""
    outputs = [(f"UV {k}", "NodeSocketVector", "traced UV"),
               (f"Normal {k}", "NodeSocketVector", "world-space normal at the hit"),
               (f"Go {k}", "NodeSocketFloat", "1 while the ray has not hit")]
    if shadow_steps:
        outputs.append((f"Shadow {k}", "NodeSocketFloat", "1 lit, 0 in the relief's shadow"))
    if k in SHORTCUT_STOPS:  # the piece classified once: its brick is shaded without classifying the hit UV
        outputs += [(f"ID {k}", "NodeSocketFloat", "brick id of the hit piece"),
                    (f"Mask {k}", "NodeSocketFloat", "1 where the hit piece is a brick, 0 on mortar")]
    if k == 0:
        outputs.append((QUICK_GO, "NodeSocketFloat", "0 where a quick test finds the hit in the entry piece, else 1"))
    return outputs


def ensure(height, *, name=None, cell_steps=core.CELL_STEPS.default, shadow_steps=0, uv_map="UVMap", values=None,
           stops=(), repeat_zone=False):
    """The exact tracer group ``name`` for the brick ``values`` (reused when unchanged);
    ``stops`` and ``repeat_zone`` as :func:`build`."""
    core.check_exact(values or {})
    if not (isinstance(cell_steps, int) and not isinstance(cell_steps, bool)
            and core.CELL_STEPS.min <= cell_steps <= core.CELL_STEPS.max):
        raise ValueError(f"cell_steps={cell_steps!r}: allowed is a whole number 1 to {core.CELL_STEPS.max}")
    pom_core.check_count("shadow_steps", shadow_steps, pom_core.MAX_SHADOW)
    from .brick import _values

    options = dict(height=height.name, cell_steps=cell_steps, shadow_steps=shadow_steps, uv_map=uv_map,
                   values=_values(values or {}), **({"stops": list(stops)} if stops else {}),
                   **({REPEAT_ZONE_OPTION: True} if pom.check_repeat_zone(repeat_zone) else {}))
    return TECHNIQUE.ensure(options, lambda tree: build(tree, height, cell_steps=cell_steps, shadow_steps=shadow_steps,
                                                         uv_map=uv_map, values=values, stops=stops,
                                                         repeat_zone=repeat_zone), name)
