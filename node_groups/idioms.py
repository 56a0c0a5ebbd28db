# SPDX-License-Identifier: GPL-3.0-or-later
"""Node idioms several techniques build the same way: the UV map's tangent sign, an exact
select between two values, and sums over a list of sockets. Each returns :class:`~.graph.S`.
"""

from functools import reduce

NORMAL_MAP_PROBE = (0.5, 0.75, 1.0, 1.0)  # tangent space (0, 0.5, 1): leans towards +bitangent


def bitangent_sign(g, n_cross_t, uv_map):
    """+1, or -1 on mirrored UV islands of ``uv_map`` (where V runs along -N × T).

    The Tangent node is unsigned; a Normal Map node of the same UV map fed the fixed
    tangent-space vector (0, 0.5, 1) leans towards the signed bitangent, so
    ``sign = sign(dot(output, N × T))`` (``n_cross_t``: N × T; one Math node for the sign).
    ``""`` is the active render UV map. The frame's bitangent is then ``sign · N × T``, built
    from the Geometry node's normal and the Tangent node, rather than the Normal Map node's own
    bitangent (fed tangent-space (0, 1, 0)), which Cycles forms in object space and turns as a
    normal: on an object stretched 955:1 (a plane seen 89.97° from its normal, squeezed to
    keep its image rows) it leans 0.995 of the way onto the normal, and at 11.5:1 it moves
    POM's traced UVs at 85° by up to 0.0023.
    """
    probe = g.node("ShaderNodeNormalMap", {"Color": NORMAL_MAP_PROBE}, space="TANGENT", uv_map=uv_map,
                   label="Bitangent sign")
    return g.math("SIGN", g.dot(g.out(probe, "Normal"), n_cross_t))


def select(g, flag, when_one, when_zero, not_flag=None):
    """``when_one`` where ``flag`` is 1, ``when_zero`` where it is 0, for float sockets or numbers.

    Written ``when_one·flag + when_zero·(1 - flag)``: one product is exactly 0, the other
    the value times 1, so a huge value beside a moderate one stays exact (a Mix node computes
    ``a + f·(b - a)``, which loses it). ``not_flag``: ``1 - flag`` when already built.
    """
    if isinstance(when_zero, (int, float)) and when_zero == 0.0:
        return flag * when_one
    weight = (1.0 - flag) if not_flag is None else not_flag
    rest = weight if isinstance(when_zero, (int, float)) and when_zero == 1.0 else when_zero * weight
    return g.math("MULTIPLY_ADD", when_one, flag, rest)


def fold(values, combine=lambda a, b: a + b):
    """``combine`` applied left to right: ``((v0 ∘ v1) ∘ v2) …`` (the sum by default)."""
    return reduce(combine, values)
