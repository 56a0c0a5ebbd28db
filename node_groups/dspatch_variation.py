# SPDX-License-Identifier: GPL-3.0-or-later
"""DSPatch variation of heightmaps (thesis §4.4.3, figures 4.11-4.14) as node groups.

Patches of a baked DSPatchmap (an EXR of ``columns × rows`` patches of ``size²`` texels, see
``addon/core/patchmap.py``) vary existing heights or build new ones:

- use case 1 (:func:`ensure`, :func:`brick_variation_height`,
  :func:`image_variation_height`): per brick (or per id of an id image) one patch, chosen by
  the hash of the id, read at the brick's local UV and added to the height scaled by an
  intensity mask (bricks rough, mortar flat by default, or any mask), clamped to 0..1 (the
  tracer's height range);
- use case 2 (:func:`patch_heightmap_group`): a heightmap made only of patches, four layers of
  cells shifted by half a cell and blended with sin² weights so no patch border shows.

Every group with a "UV" input and a "Height" output is a height source for the tracer. The
arithmetic follows ``addon/core/brick.py`` (section "DSPatch variation"), the spec.
"""

import math

from ..addon.core import dspatch as core
from .brick import _values, ensure as brick_group
from .graph import Graph, Technique, add_param, add_socket, group_node

# One version for the variation group and the height groups built around it.
TECHNIQUE = Technique("dspatch", "Bumpkit DSPatch Variation", version=2, parameters=core.PARAMS)
INTENSITY, MORTAR_INTENSITY, PATCH_SEED = core.INTENSITY, core.MORTAR_INTENSITY, core.PATCH_SEED
CELLS_X, CELLS_Y, AMPLITUDE, OFFSET = core.CELLS_X, core.CELLS_Y, core.AMPLITUDE, core.OFFSET


def check_layout(layout):
    """(columns, rows, size) from a ``patchmap.Layout`` or a triple; ``ValueError`` otherwise."""
    if hasattr(layout, "columns"):
        layout = (layout.columns, layout.rows, layout.size)
    try:
        columns, rows, size = (int(x) for x in layout)
    except (TypeError, ValueError):
        raise ValueError(f"layout={layout!r}: must be a patchmap Layout or (columns, rows, size)") from None
    if columns < 1 or rows < 1 or size < 2:
        raise ValueError(f"layout={layout!r}: columns and rows must be ≥ 1 and size ≥ 2")
    return columns, rows, size


def check_repeat(repeat):
    """(x, y) cells per tile as floats, each a finite number 1 to 10000; ``ValueError`` otherwise."""
    try:
        x, y = (float(c) for c in repeat)
    except (TypeError, ValueError):
        raise ValueError(f"repeat={repeat!r}: allowed are two numbers (cells per tile along U, V), "
                         "each 1 to 10000") from None
    if not all(math.isfinite(c) and 1.0 <= c <= 1e4 for c in (x, y)):
        raise ValueError(f"repeat={repeat!r}: allowed are two numbers (cells per tile along U, V), each 1 to 10000")
    return x, y


def patch_index(g, brick_id, seed, count):
    """min(floor(r · count), count - 1), r = White Noise 3D value at (id, seed, 2)."""
    noise = g.node("ShaderNodeTexWhiteNoise", {"Vector": g.combine(brick_id, seed, 2.0)}, noise_dimensions="3D")
    return g.min(g.floor(g.out(noise, "Value") * float(count)), float(count - 1))


def read_patch(g, image, layout, k, s, t):
    """Bilinear read of patch ``k`` at local (s, t) (clamped to 0..1), as ``core.brick.patch_uv``."""
    columns, rows, size = layout
    s, t = g.clamp(s), g.clamp(t)
    row = g.floor((k + 0.5) / float(columns))
    col = k - row * float(columns)
    span = float(size - 1)
    u = (col * float(size) + 0.5 + s * span) / float(columns * size)
    v = 1.0 - (row * float(size) + 0.5 + (1.0 - t) * span) / float(rows * size)
    return g.image(image, g.combine(u, v, 0.0), interpolation="Linear", extension="EXTEND").x


def build(tree, image, layout):
    """(Height, ID, Local UV, Mask, Intensity, Mortar Intensity, Patch Seed) → (Height, Patch)."""
    add_socket(tree, "Height", "INPUT", "NodeSocketFloat", default=1.0)
    add_socket(tree, "ID", "INPUT", "NodeSocketFloat", description="picks the patch (by its hash)")
    add_socket(tree, "Local UV", "INPUT", "NodeSocketVector", description="where to read the patch (0..1)")
    add_socket(tree, "Mask", "INPUT", "NodeSocketFloat", default=1.0, min_value=0.0, max_value=1.0,
               description="1: Intensity applies, 0: Mortar Intensity")
    for param in (INTENSITY, MORTAR_INTENSITY, PATCH_SEED):
        add_param(tree, param)
    add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
    add_socket(tree, "Patch", "OUTPUT", "NodeSocketFloat", description="the patch value (patch units)")
    g = Graph(tree)
    columns, rows, size = layout
    k = patch_index(g, g.input("ID"), g.input(PATCH_SEED.name), columns * rows)
    local = g.input("Local UV")
    value = read_patch(g, image, layout, k, local.x, local.y)
    mask = g.input("Mask")
    weight = mask * g.input(INTENSITY.name) + (1.0 - mask) * g.input(MORTAR_INTENSITY.name)
    # clamped to the tracer's 0..1 like the brick height (core.brick.vary_bricks)
    g.output("Height", g.clamp(g.input("Height") + weight * value))
    g.output("Patch", value)
    return tree


def ensure(image, layout, *, name=None):
    """The use-case-1 group ``name`` (default "Bumpkit DSPatch Variation") for the patchmap
    ``image`` with ``layout``."""
    layout = check_layout(layout)
    return TECHNIQUE.ensure({"image": image.name, "layout": list(layout)},
                            lambda tree: build(tree, image, layout), name)


node = group_node  # a Group node of a variation group with its inputs (name → value) set


def _set_defaults(tree, values):
    for item in tree.interface.items_tree:
        if item.item_type == "SOCKET" and item.in_out == "INPUT" and item.name in values:
            item.default_value = values[item.name]


def brick_variation_height(image, layout, *, intensity=INTENSITY.default, mortar_intensity=MORTAR_INTENSITY.default,
                           patch_seed=PATCH_SEED.default, name="Bumpkit Brick DSPatch Height", **brick_values):
    """(UV) → (Height, Patch): the brick height with a per-brick patch (figure 4.14); a tracer
    height source. ``brick_values`` as ``addon.core.brick.brick_field``."""
    layout = check_layout(layout)
    for param, value in ((INTENSITY, intensity), (MORTAR_INTENSITY, mortar_intensity), (PATCH_SEED, patch_seed)):
        param.check(value)
    checked = _values(brick_values)
    bricks = brick_group(f"{name} Brick", color=False, **checked)
    variation = ensure(image, layout, name=f"{name} Variation")
    settings = {INTENSITY.name: intensity, MORTAR_INTENSITY.name: mortar_intensity, PATCH_SEED.name: patch_seed}

    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        for param in (INTENSITY, MORTAR_INTENSITY, PATCH_SEED):
            add_param(tree, param)
        _set_defaults(tree, settings)
        add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
        add_socket(tree, "Patch", "OUTPUT", "NodeSocketFloat")
        g = Graph(tree)
        brick = g.node("ShaderNodeGroup", [g.input("UV")], node_tree=bricks, label="Brick")
        node = g.node("ShaderNodeGroup", {"Height": g.out(brick, "Height"), "ID": g.out(brick, "ID"),
                                          "Local UV": g.out(brick, "Local UV"), "Mask": g.out(brick, "Mask"),
                                          INTENSITY.name: g.input(INTENSITY.name),
                                          MORTAR_INTENSITY.name: g.input(MORTAR_INTENSITY.name),
                                          PATCH_SEED.name: g.input(PATCH_SEED.name)},
                      node_tree=variation, label="DSPatch variation")
        g.output("Height", g.out(node, "Height"))
        g.output("Patch", g.out(node, "Patch"))

    options = {"bricks": checked, "image": image.name, "layout": list(layout), "settings": settings}
    return TECHNIQUE.ensure(options, build, name)


def image_variation_height(height_image, image, layout, *, id_image=None, mask_image=None, repeat=(8.0, 8.0),
                           intensity=INTENSITY.default, mortar_intensity=MORTAR_INTENSITY.default,
                           patch_seed=PATCH_SEED.default, name="Bumpkit Image DSPatch Height"):
    """(UV) → (Height): an image heightmap plus patches. The patch per point comes from the hash
    of ``id_image``'s red channel (closest texel; without it, of the cell of a ``repeat`` grid),
    read at the cell-local UV of ``repeat`` cells per tile (1 to 10000 each); ``mask_image`` (red,
    linear) is the intensity mask (default 1 everywhere). The height is clamped to 0..1."""
    layout = check_layout(layout)
    for param, value in ((INTENSITY, intensity), (MORTAR_INTENSITY, mortar_intensity), (PATCH_SEED, patch_seed)):
        param.check(value)
    repeat = check_repeat(repeat)
    variation = ensure(image, layout, name=f"{name} Variation")

    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
        g = Graph(tree)
        uv = g.input("UV")
        base = g.image(height_image, uv).x
        x, y = uv.x * repeat[0], uv.y * repeat[1]
        local = g.combine(g.fract(x), g.fract(y), 0.0)
        if id_image is not None:
            ident = g.image(id_image, uv, interpolation="Closest").x
        else:
            ident = g.floor(g.fract(uv.y) * repeat[1]) * repeat[0] + g.floor(g.fract(uv.x) * repeat[0])
        mask = g.image(mask_image, uv).x if mask_image is not None else 1.0
        node = g.node("ShaderNodeGroup", {"Height": base, "ID": ident, "Local UV": local, "Mask": mask,
                                          INTENSITY.name: intensity, MORTAR_INTENSITY.name: mortar_intensity,
                                          PATCH_SEED.name: patch_seed},
                      node_tree=variation, label="DSPatch variation")
        g.output("Height", g.out(node, "Height"))

    options = {"height": height_image.name, "image": image.name, "layout": list(layout),
               "id": getattr(id_image, "name", None), "mask": getattr(mask_image, "name", None),
               "repeat": list(repeat), "settings": [intensity, mortar_intensity, patch_seed]}
    return TECHNIQUE.ensure(options, build, name)


def build_patch_heightmap(tree, image, layout, values):
    """Use case 2: (UV, Cells X, Cells Y, Patch Seed, Amplitude, Offset) → (Height)."""
    add_socket(tree, "UV", "INPUT", "NodeSocketVector")
    for param in (CELLS_X, CELLS_Y, PATCH_SEED, AMPLITUDE, OFFSET):
        add_param(tree, param)
    _set_defaults(tree, values)
    add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
    g = Graph(tree)
    uv = g.input("UV")
    nx, ny = g.input(CELLS_X.name), g.input(CELLS_Y.name)
    columns, rows, size = layout
    seed = g.input(PATCH_SEED.name)
    total = None
    for layer, (ox, oy) in enumerate(((0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5))):
        x = (uv.x - g.floor(uv.x)) * nx + ox
        y = (uv.y - g.floor(uv.y)) * ny + oy
        cx, cy = g.floor(x), g.floor(y)
        cx = cx - nx * g.greater(cx, nx - 0.5)
        cy = cy - ny * g.greater(cy, ny - 0.5)
        s, t = x - g.floor(x), y - g.floor(y)
        cell = cy * nx + cx + nx * ny * float(layer)
        k = patch_index(g, cell, seed, columns * rows)
        wx = g.math("SINE", s * math.pi)
        wy = g.math("SINE", t * math.pi)
        term = (wx * wx) * (wy * wy) * read_patch(g, image, layout, k, s, t)
        total = term if total is None else total + term
    g.output("Height", g.input(OFFSET.name) + g.input(AMPLITUDE.name) * total)
    return tree


def patch_heightmap_group(image, layout, *, cells=(4, 4), patch_seed=0.0, amplitude=AMPLITUDE.default,
                          offset=OFFSET.default, name="Bumpkit Patch Heightmap"):
    """The use-case-2 height source (UV) → (Height) made of the patches of ``image``."""
    layout = check_layout(layout)
    values = {CELLS_X.name: CELLS_X.check(float(cells[0])), CELLS_Y.name: CELLS_Y.check(float(cells[1])),
              PATCH_SEED.name: PATCH_SEED.check(patch_seed), AMPLITUDE.name: AMPLITUDE.check(amplitude),
              OFFSET.name: OFFSET.check(offset)}
    return TECHNIQUE.ensure({"image": image.name, "layout": list(layout), "values": values},
                            lambda tree: build_patch_heightmap(tree, image, layout, values), name)

