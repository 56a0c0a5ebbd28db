# SPDX-License-Identifier: GPL-3.0-or-later
"""The two small groups every SPS group shares: the patch hash and the per-sample normal."""

from ...addon.core import sps as core
from ..graph import Graph, add_socket, ensure_group

HASH_GROUP = "Bumpkit SPS Hash"
NORMAL_GROUP = "Bumpkit SPS Normal"
SUBGROUP_VERSION = 2


def _permute(g, x):
    """((34 x + 1) x) mod 289 (core.permute)."""
    return g.math("FLOORED_MODULO", (x * 34.0 + 1.0) * x, core.HASH_PRIME)


def _cube_round(g, x):
    """x³ mod 1019 (core.cube_round)."""
    return g.math("FLOORED_MODULO", g.math("FLOORED_MODULO", x * x, core.COPY_PRIME) * x, core.COPY_PRIME)


def _reduce_copy(g, x):
    """x mod 1019, twice (core.reduce_copy)."""
    return g.math("FLOORED_MODULO", g.math("FLOORED_MODULO", x, core.COPY_PRIME), core.COPY_PRIME)


def _build_hash(tree, copy):
    """core.rnd + Listing 8's bias: cell = floor(seed · c); r = hash(cell, salt) for copy 0,
    else the copies' cube rounds from Key = core.copy_key(copy, salt)."""
    keys = ("Key",) if copy else ("Salt",)
    for name in ("Seed X", "Seed Y", "Multiplier", "Half") + keys:
        add_socket(tree, name, "INPUT", "NodeSocketFloat")
    add_socket(tree, "Value", "OUTPUT", "NodeSocketFloat")
    add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
    g = Graph(tree)
    c = g.input("Multiplier")
    ix, iy = g.floor(g.input("Seed X") * c), g.floor(g.input("Seed Y") * c)
    if copy:
        h = _cube_round(g, _cube_round(g, g.input("Key") + _reduce_copy(g, ix)) + _reduce_copy(g, iy))
        r = h * float(core.COPY_SCALE)
    else:
        a = _permute(g, g.math("FLOORED_MODULO", ix, core.HASH_PRIME))
        b = _permute(g, a + g.math("FLOORED_MODULO", iy, core.HASH_PRIME))
        r = _permute(g, b + g.input("Salt")) * float(core.HASH_SCALE)
    g.output("Value", r)
    g.output("Height", r * g.input("Half") + 0.5)


def _build_normal(tree):
    """core.four_neighbour_normal → rotate_z (Formula 4.3) → blend_normals → to_world."""
    for name in ("Height", "Right", "Left", "Up", "Down", "Strength", "Cos", "Sin", "Blend"):
        add_socket(tree, name, "INPUT", "NodeSocketFloat")
    for name in ("Tangent", "Bitangent", "Normal"):
        add_socket(tree, name, "INPUT", "NodeSocketVector")
    add_socket(tree, "Normal", "OUTPUT", "NodeSocketVector")
    g = Graph(tree)
    centre, strength = g.input("Height"), g.input("Strength")
    dr, dl, da, db = ((g.input(k) - centre) * strength for k in ("Right", "Left", "Up", "Down"))
    ir, il, ia, ib = (g.math("INVERSE_SQRT", d * d + 1.0) for d in (dr, dl, da, db))
    sx, sy = ia + ib, ir + il
    unit = g.normalize(g.combine(sx * (dl * il - dr * ir), sy * (db * ib - da * ia), sy * sx))
    x, y, z = unit.x, unit.y, unit.z
    c, s, blend = g.input("Cos"), g.input("Sin"), g.input("Blend")
    rx, ry = x * c - y * s, x * s + y * c
    local = g.normalize(g.combine(rx * blend, ry * blend, (z - 1.0) * blend + 1.0))
    world = (g.scale(g.input("Tangent"), local.x) + g.scale(g.input("Bitangent"), local.y)
             + g.scale(g.input("Normal"), local.z))
    g.output("Normal", g.normalize(world))


def hash_group(copy=False):
    """The shared hash sub-group (for patch copies 1, 2, … when ``copy``)."""
    name = HASH_GROUP + (" Copy" if copy else "")
    return ensure_group(name, {"version": SUBGROUP_VERSION, "copy": bool(copy)},
                        lambda tree: _build_hash(tree, copy))


def normal_group():
    """The shared per-sample normal sub-group."""
    return ensure_group(NORMAL_GROUP, {"version": SUBGROUP_VERSION}, _build_normal)
