# SPDX-License-Identifier: GPL-3.0-or-later
"""The procedural brick node group (thesis §4.2, Listings 4 and 5).

Interface: (Vector "UV", parameters…) → (Float "Height", Color "Color", Float "ID",
Vector "Local UV", Float "Mask"). The first input and first output make it a height source
for the heightmap tracer; the group's input defaults are the values it was built with, so a
tracer that only wires "UV" gets the chosen brick. The arithmetic follows
``addon/core/brick.py`` operation by operation (it is the spec); random values come from two
White Noise 3D nodes at (ID, Seed, 0) and (ID, Seed, 1), whose hash OSL and numpy repeat.
"""

from ..addon.core import brick as core
from .graph import Graph, Technique, add_param, add_socket, group_node

PARAMS, COLORS = core.PARAMS, core.COLORS
TECHNIQUE = Technique("brick", "Bumpkit Brick", version=3, parameters=(*PARAMS, *COLORS))
OUTPUTS = (("Height", "NodeSocketFloat"), ("Color", "NodeSocketColor"), ("ID", "NodeSocketFloat"),
           ("Local UV", "NodeSocketVector"), ("Mask", "NodeSocketFloat"))
TINY = 1e-6
TINY_BEVEL = 1e-9


def _values(values):
    """Checked keyword values (defaults filled in), in the keywords of ``brick_field``."""
    core.check_params(**values)
    full = {**core.DEFAULTS, **values}
    kinds = {param.keyword: {"NodeSocketInt": int, "NodeSocketBool": bool}.get(param.socket_type, float)
             for param in PARAMS}
    return {k: (tuple(float(c) for c in v) if isinstance(v, (tuple, list)) else kinds.get(k, float)(v))
            for k, v in full.items()}


def _white_noise(g, vector):
    node = g.node("ShaderNodeTexWhiteNoise", {"Vector": vector}, noise_dimensions="3D")
    return g.out(node, "Value"), g.out(node, "Color")


def cells(g, u, v, cx, cy):
    """Listing 4 (``core.brick.brick_cells``): the position in the cell (fx, fy) and the brick id."""
    x = u - g.floor(u)
    y = v - g.floor(v)
    return cells_of_tile(g, x * cx, y * cy, cx)[:3]


def cells_of_tile(g, big_x, big_y, cx, cycles_only=False):
    """:func:`cells` from the tile position in cell units (``big_x``, ``big_y``: x·Bricks X,
    y·Bricks Y): (fx, fy, brick id, row, row parity, column before the wrap). ``cycles_only``
    wraps the column in one node (Modulo: fmod in Cycles, exact; a GPU's may divide inexactly)."""
    # whole numbers throughout (row ≥ 0), so the fused forms equal core.brick's steps exactly
    row = g.floor(big_y)
    fy = big_y - row
    parity = g.math("MODULO", row, 2.0)
    shifted = g.math("MULTIPLY_ADD", parity, 0.5, big_x)
    column = g.floor(shifted)
    fx = shifted - column
    n = g.math("CEIL", cx)
    if cycles_only:  # 0 ≤ column ≤ n: the half brick past the row's end is column 0
        col = g.math("MODULO", column, n)
    else:
        col = g.math("MULTIPLY_ADD", g.greater(column, n - 0.5), -n, column)
    return fx, fy, g.math("MULTIPLY_ADD", row, n, col), row, parity, column


def mortar_shares(g, mortar, equal, cx, cy):
    """``core.brick.mortar_shares``: the mortar's share along u, and the brick's along u and v."""
    mx = mortar * (1.0 - equal) + g.min(mortar * cx / cy, 1.0) * equal
    return mx, 1.0 - mx, 1.0 - mortar


def slope_noise(g, brick_id, seed):
    """The White Noise 3D at (id, seed, 0) that ``core.brick.brick_random`` reads: (value, colour)."""
    return _white_noise(g, g.combine(brick_id, seed, 0.0))


def random_slopes(g, brick_id, seed):
    """r0, tx, ty of ``core.brick.brick_random`` (White Noise 3D at (id, seed, 0))."""
    r0, a = slope_noise(g, brick_id, seed)
    a_rgb = g.separate(a)  # 2a - 1 fused: the doubling is exact, so it equals core.brick's steps
    return r0, g.math("MULTIPLY_ADD", a_rgb[1], 2.0, -1.0), g.math("MULTIPLY_ADD", a_rgb[2], 2.0, -1.0)


def brick_color(g, brick_id, mask, not_mask, seed, variance, brick_rgb, mortar_rgb):
    """The colour of ``core.brick.brick_field``: the brick's varied colour (White Noise 3D at
    (id, seed, 1)) where ``mask`` is 1, the mortar's where ``not_mask`` (1 - mask) is 1."""
    _, rgb = _white_noise(g, g.combine(brick_id, seed, 1.0))
    offset = g.scale(g.vmath("MULTIPLY_ADD", rgb, 2.0, -1.0), variance)  # fused: the doubling is exact
    varied = g.vmath("MAXIMUM", g.vmath("MINIMUM", brick_rgb + offset, 1.0), 0.0)
    return g.scale(mortar_rgb, not_mask) + g.scale(varied, mask)


def piece_color(g, brick_id, mask, seed, variance, brick_rgb, mortar_rgb):
    """:func:`brick_color` with the colour values built in (numbers, RGB tuples): the brick's
    varied colour ``rgb·2·variance + (brick − variance)`` (one node; the clamp to 0..1 only
    where the variance can leave it) where ``mask`` is 1, the mortar's where it is 0 (a Mix
    node, exact at both ends); the same colour up to float rounding."""
    _, rgb = _white_noise(g, g.combine(brick_id, seed, 1.0))
    varied = g.vmath("MULTIPLY_ADD", rgb, 2.0 * variance, tuple(c - variance for c in brick_rgb))
    if any(c - variance < 0.0 for c in brick_rgb):
        varied = g.vmath("MAXIMUM", varied, 0.0)
    if any(c + variance > 1.0 for c in brick_rgb):
        varied = g.vmath("MINIMUM", varied, 1.0)
    return g.mix(mask, tuple(mortar_rgb), varied)


def build(tree, values, height_only=False, color=True):
    """Build the brick field into ``tree``; ``values`` are checked keyword values (see :func:`_values`).

    ``height_only``: only the "Height" output and the nodes it needs (a lean height source for
    tracing, which instantiates it once per step); ``color=False``: no "Color" output (nor its
    inputs and nodes)."""
    color = color and not height_only
    add_socket(tree, "UV", "INPUT", "NodeSocketVector", description="texture coordinate; the tile is 0..1")
    for param in PARAMS:
        socket = add_param(tree, param)
        socket.default_value = values[param.keyword]
    for param in COLORS if color else ():
        add_socket(tree, param.name, "INPUT", param.socket_type, default=(*values[param.keyword], 1.0),
                   description=param.description)
    for name, socket_type in OUTPUTS[:1] if height_only else OUTPUTS:
        if color or name != "Color":
            add_socket(tree, name, "OUTPUT", socket_type)

    g = Graph(tree)
    uv = g.input("UV")
    cx, cy, mortar = g.input("Bricks X"), g.input("Bricks Y"), g.input("Mortar")

    fx, fy, brick_id = cells(g, uv.x, uv.y, cx, cy)
    mx, bx, by = mortar_shares(g, mortar, g.input("Equal Joints"), cx, cy)

    # Listing 5: mask and local UV of bricks and mortar pieces
    in_y = g.less(fy, by)
    mask = g.less(fx, bx) * in_y
    brick_u, brick_v = fx / g.max(bx, TINY), fy / g.max(by, TINY)
    if height_only:
        # the height reads the local UV only on bricks (mask 1), where it is the brick's own:
        # the same numbers without the mortar pieces' nodes
        lu, lv = brick_u, brick_v
    else:
        strip = 1.0 - in_y  # the mortar strip above the row
        not_mask = 1.0 - mask
        side_u = (fx - bx) / g.max(mx, TINY)
        strip_v = (fy - by) / g.max(mortar, TINY)
        mortar_u = side_u * (1.0 - strip) + fx * strip
        mortar_v = brick_v * (1.0 - strip) + strip_v * strip
        lu = mortar_u * not_mask + brick_u * mask
        lv = mortar_v * not_mask + brick_v * mask

    # per-brick random values
    r0, tx, ty = random_slopes(g, brick_id, g.input("Seed"))

    # height: tilted, lowered top; mortar depth; smooth bevel
    ramp = (g.abs(tx) * 0.5 - tx * (lu - 0.5)) + (g.abs(ty) * 0.5 - ty * (lv - 0.5))
    top = 1.0 - g.input("Height Variance") * r0 - g.input("Tilt") * 0.5 * ramp
    mortar_level = 1.0 - g.input("Mortar Depth")
    dx = g.min(fx, bx - fx) / cx
    dy = g.min(fy, by - fy) / cy
    t = g.math("DIVIDE", g.min(dx, dy), g.max(g.input("Bevel"), TINY_BEVEL), clamp=True)
    profile = t * t * (3.0 - t * 2.0)
    height = mortar_level + (mask * profile) * (top - mortar_level)
    height = g.max(g.min(height, 1.0), 0.0)

    g.output("Height", height)
    if height_only:
        return tree
    if color:
        g.output("Color", brick_color(g, brick_id, mask, not_mask, g.input("Seed"), g.input("Color Variance"),
                                      g.input("Brick Color"), g.input("Mortar Color")))
    g.output("ID", brick_id)
    g.output("Local UV", g.combine(lu, lv, 0.0))
    g.output("Mask", mask)
    return tree


def ensure(name=None, *, height_only=False, color=True, **values):
    """The brick node group ``name`` (default "Bumpkit Brick") whose input defaults are ``values``
    (keywords of ``addon.core.brick.brick_field``); same values reuse it, changed values rebuild
    it in place. ``height_only`` builds only the "Height" output (the height source for
    tracing); ``color=False`` leaves out the colour (Height, ID, Local UV, Mask remain).
    """
    checked = _values(values)
    options = {"values": checked, "height_only": bool(height_only), "color": bool(color)}
    return TECHNIQUE.ensure(options, lambda tree: build(tree, checked, bool(height_only), bool(color)), name)


node = group_node  # a Group node of a brick group, its UV wired (Texture Coordinate UV by default)
