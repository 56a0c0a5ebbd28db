# SPDX-License-Identifier: GPL-3.0-or-later
"""The one-click "Brick wall" material: brick height → heightmap tracing → normals → Principled BSDF.

The procedural brick (``node_groups/brick.py``) is the tracer's height source (a lean
height-only copy, instantiated once per step); the full brick group is evaluated once more at
the traced UV for the per-brick colour, the mask (mortar colour and roughness) and the id.
Self-shadowing (optional) multiplies the base colour by the tracer's shadow factor towards
``light_direction`` (world space, towards the light; or driven by a light object), the classic
parallax-mapping approximation. In the sidebar it is the generator "Brick Wall"
(:data:`GENERATORS`).
"""

from dataclasses import replace

import bpy

from ..addon import compat
from ..addon.core import pom as pom_core
from ..addon.core.params import Param
from .brick import ensure as brick_group, node as brick_node
from .pom import ensure as ensure_pom_group, node as pom_node

DEPTH = replace(pom_core.UV_DEPTH, default=0.03, description="depth of height 0 below the brick tops")
BRICK_ROUGHNESS = Param("Brick Roughness", 0.75, 0.0, 1.0, description="Principled roughness of the bricks")
MORTAR_ROUGHNESS = Param("Mortar Roughness", 0.95, 0.0, 1.0, description="Principled roughness of the mortar")
TEXEL = Param("Normal Texel", 1 / 1024, 1e-6, 0.1, unit="UV units", description="neighbour distance of the normals")
AOV_NAMES = {"brick_id": "VALUE", "brick_mask": "VALUE", "traced_uv": "COLOR", "traced_height": "VALUE"}


def _math(tree, operation, a, b):
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = operation
    for socket, value in zip(node.inputs, (a, b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        else:
            socket.default_value = value
    return node.outputs[0]


def brick_wall_material(name="Brick Wall", *, obj=None, **options):
    """The material ``name`` (rebuilt in place when it exists, so objects stay linked), built by
    :func:`build_brick_wall` with ``options``; with ``obj`` it is assigned to that object."""
    existing = bpy.data.materials.get(name)
    material = existing or compat.new_material(name)
    try:
        build_brick_wall(material, **options)
    except BaseException:
        if existing is None:
            bpy.data.materials.remove(material)  # no half-built material left behind
        raise
    if obj is not None:
        obj.data.materials.clear()
        obj.data.materials.append(material)
    return material


def build_brick_wall(material, *, depth=DEPTH.default, min_steps=8, max_steps=32, refinement="pom",
                     refine_steps=4, self_shadow=False, shadow_steps=8, light_direction=(0.3, -0.4, 1.0),
                     brick_roughness=BRICK_ROUGHNESS.default, mortar_roughness=MORTAR_ROUGHNESS.default,
                     normal_scheme=4, texel=TEXEL.default, uv_map="UVMap", aovs=False, height_source=None,
                     dspatch=None, light=None, **brick_values):
    """Fill ``material``'s node tree; its node groups are named after the material.

    ``brick_values``: keywords of ``addon.core.brick.brick_field``; ``depth`` (UV units),
    ``min_steps``/``max_steps``/``refinement``/``refine_steps`` go to the tracer; ``self_shadow``
    with ``shadow_steps`` samples towards ``light_direction``; ``normal_scheme`` as
    ``node_groups/normals.py`` (2, 4, 8, "central", "sobel") with neighbours ``texel`` UV units
    apart; ``aovs`` adds AOV outputs (see :data:`AOV_NAMES`); ``light`` (a light object) drives
    the shadow's light direction instead of ``light_direction``.
    ``height_source``: trace this height group or image instead of the procedural height (e.g.
    the same brick baked into an image); colour, mask and id still come from the procedure.
    ``dspatch``: DSPatch variation per brick, a dict with ``image`` (a baked patchmap),
    ``layout`` (its ``patchmap.Layout`` or (columns, rows, size)), optional ``intensity``,
    ``mortar_intensity``, ``patch_seed`` and ``target``: ``"height"`` (traced, figure 4.14) or
    ``"normals"`` (the plain brick is traced, the normals see the patches, figure 4.13);
    ``target="height"`` with a ``height_source`` is refused (the source would hide the patches).
    """
    for param, value in ((DEPTH, depth), (BRICK_ROUGHNESS, brick_roughness), (MORTAR_ROUGHNESS, mortar_roughness),
                         (TEXEL, texel)):
        param.check(value)
    if not (isinstance(min_steps, int) and 1 <= min_steps <= max_steps):
        raise ValueError(f"min_steps={min_steps!r}: allowed is a whole number 1 to max_steps={max_steps}")
    options = dict(dspatch or {})
    target = options.pop("target", "height")
    if dspatch is not None and target not in ("height", "normals"):
        raise ValueError(f"dspatch target={target!r}: allowed are 'height' and 'normals'")
    if dspatch is not None and target == "height" and height_source is not None:
        source = getattr(height_source, "name", height_source)
        raise ValueError(f"dspatch target='height' with height_source={source!r}: the patches vary the "
                         "procedural brick height, which height_source replaces; allowed are "
                         "target='normals' or no height_source")
    name = material.name
    height = height_source or brick_group(f"{name} Height", height_only=True, **brick_values)
    varied = None
    if dspatch is not None:
        from .dspatch_variation import brick_variation_height

        varied = brick_variation_height(options.pop("image"), options.pop("layout"), name=f"{name} DSPatch Height",
                                        **options, **brick_values)
        if target == "height":
            height = varied
            varied = None  # the tracer's own normals already see the patches
    bricks = brick_group(f"{name} Brick", **brick_values)
    tracer = ensure_pom_group(height, name=f"{name} Tracing", max_steps=max_steps, refinement=refinement,
                              refine_steps=refine_steps, shadow_steps=shadow_steps if self_shadow else 0,
                              normal_scheme=normal_scheme, uv_map=uv_map)

    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    tree.links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])

    trace = pom_node(tree, tracer, uv_map=uv_map)
    trace.inputs["Depth"].default_value = depth
    trace.inputs["Min Steps"].default_value = min_steps
    trace.inputs["Texel U"].default_value = texel
    trace.inputs["Texel V"].default_value = texel
    if self_shadow:
        trace.inputs["Light Direction"].default_value = light_direction
        if light is not None:  # the direction towards the light, world space
            from .lights import drive_light_direction

            drive_light_direction(trace.inputs["Light Direction"], light)
    brick = brick_node(tree, bricks, trace.outputs["UV"])

    color = brick.outputs["Color"]
    if self_shadow:
        shade = tree.nodes.new("ShaderNodeVectorMath")
        shade.operation = "SCALE"
        tree.links.new(color, shade.inputs[0])
        tree.links.new(trace.outputs["Shadow"], shade.inputs["Scale"])
        color = shade.outputs["Vector"]
    tree.links.new(color, bsdf.inputs["Base Color"])
    mask = brick.outputs["Mask"]
    roughness = _math(tree, "MULTIPLY_ADD", mask, brick_roughness - mortar_roughness)
    roughness.node.inputs[2].default_value = mortar_roughness
    tree.links.new(roughness, bsdf.inputs["Roughness"])
    if varied is None:
        tree.links.new(trace.outputs["Normal"], bsdf.inputs["Normal"])
    else:  # normals of the varied height at the traced UV
        from .normals import ensure as ensure_normal_group

        normal_group = ensure_normal_group(varied, scheme=normal_scheme, world=True, uv_map=uv_map,
                                           name=f"{name} DSPatch Normal")
        normal = tree.nodes.new("ShaderNodeGroup")
        normal.node_tree = normal_group
        tree.links.new(trace.outputs["UV"], normal.inputs["UV"])
        normal.inputs["Strength"].default_value = depth
        normal.inputs["Texel U"].default_value = texel
        normal.inputs["Texel V"].default_value = texel
        tree.links.new(normal.outputs["World Normal"], bsdf.inputs["Normal"])

    if aovs:
        from ..addon.render import aov_output

        aov_output(tree, brick.outputs["ID"], "brick_id")
        aov_output(tree, mask, "brick_mask")
        aov_output(tree, trace.outputs["UV"], "traced_uv")
        aov_output(tree, trace.outputs["Height"], "traced_height")
    for index, node in enumerate(tree.nodes):
        if node.location.length == 0:
            node.location = (200.0 * (index % 6) - 800.0, -250.0 * (index // 6))
    output.location = (600.0, 0.0)
    bsdf.location = (300.0, 0.0)
    material["bumpkit_brick_wall"] = True
    return material


# ------------------------------------------------------------------------------------------
# the sidebar generator (listed by the add-on's generator registry)

MAX_STEPS = pom_core.STEPS
MIN_STEPS = replace(pom_core.MIN_STEPS, description="linear search steps head-on")
SHADOW_STEPS = pom_core.SHADOW_STEPS


def _generator_build(material, values, backend, light):
    from ..addon.core.brick import keyword_values

    brick = keyword_values(values)
    shadow_steps = int(values[SHADOW_STEPS.name])
    build_brick_wall(material, depth=values[DEPTH.name], min_steps=min(int(values[MIN_STEPS.name]),
                                                                       int(values[MAX_STEPS.name])),
                     max_steps=int(values[MAX_STEPS.name]), self_shadow=shadow_steps > 0,
                     shadow_steps=max(shadow_steps, 1), brick_roughness=values[BRICK_ROUGHNESS.name],
                     mortar_roughness=values[MORTAR_ROUGHNESS.name], texel=values[TEXEL.name], light=light,
                     uv_map="", **brick)  # "": the object's active UV map, whatever its name


def _generators():
    from ..addon.generators import Generator
    from .brick import PARAMS

    # joints of one width look like laid brick; the node group keeps the thesis' share per axis
    sidebar_params = tuple(replace(p, default=True) if p.name == "Equal Joints" else p for p in PARAMS)
    return (Generator(key="brick_wall", label="Brick Wall",
                      description="Procedural brick traced with parallax occlusion mapping: per-brick colour, "
                                  "mortar colour and roughness, optional self-shadow",
                      options=(*sidebar_params, DEPTH, MIN_STEPS, MAX_STEPS, SHADOW_STEPS, BRICK_ROUGHNESS,
                               MORTAR_ROUGHNESS, TEXEL),
                      build=_generator_build, uses_light=True, icon="MOD_BUILD"),)


def __getattr__(name):  # GENERATORS on first use (the generator registry imports this module)
    if name == "GENERATORS":
        return _generators()
    raise AttributeError(name)
