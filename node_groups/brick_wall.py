# SPDX-License-Identifier: GPL-3.0-or-later
"""The one-click "Brick wall" material: brick height → heightmap tracing → normals → Principled BSDF.

The procedural brick (``node_groups/brick.py``) is the tracer's height source (a lean
height-only copy, instantiated once per step); the full brick group is evaluated once more at
the traced UV for the per-brick colour, the mask (mortar colour and roughness) and the id.
Self-shadowing (optional) multiplies the base colour by the tracer's shadow factor towards
``light_direction`` (world space, towards the light; or driven by a light object), the classic
parallax-mapping approximation. In the sidebar it is the generator "Brick Wall"
(``addon/generators/brick_wall.py``).
"""

import hashlib
import json
from dataclasses import replace

import bpy

from ..addon import compat
from ..addon.core import pom as pom_core
from ..addon.core.params import Param
from .brick import ensure as brick_group
from .graph import Graph, aov_output
from .pom import (EARLY_OUT_BRANCHES, cone_map_image, early_out_shader,
                  early_out_stops as pom_early_out_stops, ensure as ensure_pom_group, remove_stale_cone_maps)
from .tags import TAG

DEPTH = replace(pom_core.UV_DEPTH, default=0.03, description="depth of height 0 below the brick tops")
BRICK_ROUGHNESS = Param("Brick Roughness", 0.75, 0.0, 1.0, description="Principled roughness of the bricks")
MORTAR_ROUGHNESS = Param("Mortar Roughness", 0.95, 0.0, 1.0, description="Principled roughness of the mortar")
TEXEL = Param("Normal Texel", 1 / 1024, 1e-6, 0.1, unit="UV units", description="neighbour distance of the normals")
AOV_NAMES = {"brick_id": "VALUE", "brick_mask": "VALUE", "traced_uv": "COLOR", "traced_height": "VALUE"}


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
                     dspatch=None, light=None, bake_size=0, camera_rays_only=False, search="linear", tracing="steps",
                     cell_steps=None, early_out=True, repeat_zone=False, **brick_values):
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
    ``bake_size`` n > 0: trace the same height (patches included) baked by numpy into an n² float
    image (see :func:`baked_height_image`), so a linear step reads one texel instead of running
    the brick procedure; 0 traces the procedure itself. ``search`` "cone" (with a bake): the tracer
    steps by the cones of a cone map baked from that image (``pom.cone_map_image``), cached alike.
    ``camera_rays_only``: rays other than camera rays (reflections, bounced light, shadows) see a
    plain Principled BSDF with the untraced brick colour; Cycles then skips the tracing for them.
    ``tracing``: ``"steps"`` (the linear search above) or ``"exact"`` (``node_groups/brick_trace.py``:
    the ray meets the brick planes exactly, ``cell_steps`` pieces at most, default
    :func:`exact_cell_steps`; Bevel 0, the procedural height only: no ``dspatch`` height,
    ``height_source`` or ``bake_size``). ``early_out`` (either tracer, where
    ``compat.cycles_early_out`` allows it): Cycles renders a tree of
    Mix Shaders that stops after the stage where the ray hits (see :func:`_early_out`), EEVEE the
    one chain of all stages (each engine has its own Material Output); ``False``: one chain for
    both. ``repeat_zone`` (Blender 5.0+; not with the cone search): the linear search's stages and
    the self-shadow samples as Repeat Zones (``pom.build``; the exact tracer's shadow samples).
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
    if not (isinstance(bake_size, int) and (bake_size == 0 or 16 <= bake_size <= MAX_BAKE_SIZE)):
        raise ValueError(f"bake_size={bake_size!r}: allowed are 0 (no bake) and whole numbers 16 to {MAX_BAKE_SIZE}")
    pom_core.check_search(search)
    if search == "cone" and not bake_size:
        raise ValueError("search='cone' with bake_size=0: allowed is a baked height (bake_size 16 to "
                         f"{MAX_BAKE_SIZE}); the procedural height has no cone map")
    if bake_size and height_source is not None:
        raise ValueError(f"bake_size={bake_size} with height_source={getattr(height_source, 'name', height_source)!r}: "
                         "the bake replaces the height source; allowed is one of them")
    if tracing not in TRACINGS:
        raise ValueError(f"tracing={tracing!r}: allowed are {', '.join(map(repr, TRACINGS))}")
    if tracing == "exact":
        exact_refusal = exact_tracing_refusal(brick_values, dspatch, target, height_source, bake_size)
        if exact_refusal:
            raise ValueError(f"tracing='exact': {exact_refusal}")
    tracer_kind = "exact brick" if tracing == "exact" else "heightmap" if bake_size else "brick steps"  # Cycles' costs
    steps = None if tracing != "exact" else exact_cell_steps(depth, brick_values) if cell_steps is None else cell_steps
    stack_refusal = cycles_stack_refusal(tracer_kind, steps, shadow_steps if self_shadow else 0, camera_rays_only)
    if stack_refusal:
        raise ValueError(stack_refusal)
    name = material.name
    height = height_source or brick_group(f"{name} Height", height_only=True, **brick_values)
    varied = None
    if dspatch is not None:
        from .dspatch_variation import brick_variation_height

        varied = brick_variation_height(options["image"], options["layout"], name=f"{name} DSPatch Height",
                                        **_variation_options(options), **brick_values)
        if target == "height":
            height = varied
            varied = None  # the tracer's own normals already see the patches
    if bake_size:
        from .normals import image_height_group

        image = baked_height_image(name, brick_values, bake_size, dspatch if target == "height" else None)
        if search == "cone":
            height = cone_map_image(image, wrap=True, owner=name)
        else:
            height = image_height_group(image, interpolation="Linear", extension="REPEAT", name=f"{name} Baked Height")
    bricks = brick_group(f"{name} Brick", **brick_values)
    stops = ()
    if tracing == "exact":
        from .brick_trace import ensure as ensure_exact_group

        early_out = early_out and compat.cycles_early_out(tracer_kind, steps, shadow_steps if self_shadow else 0)
        stops = early_out_stops(steps, camera_rays_only) if early_out else ()
        tracer = ensure_exact_group(height, name=f"{name} Tracing", cell_steps=steps,
                                    shadow_steps=shadow_steps if self_shadow else 0, uv_map=uv_map,
                                    values=brick_values, stops=stops, repeat_zone=repeat_zone)
    else:
        early_out = early_out and compat.cycles_early_out(tracer_kind, max_steps, shadow_steps if self_shadow else 0)
        stops = steps_early_out_stops(max_steps, camera_rays_only) if early_out else ()
        tracer = ensure_pom_group(height, name=f"{name} Tracing", max_steps=max_steps, refinement=refinement,
                                  refine_steps=refine_steps, shadow_steps=shadow_steps if self_shadow else 0,
                                  normal_scheme=normal_scheme, uv_map=uv_map, search=search, stops=stops,
                                  repeat_zone=repeat_zone)

    tree = material.node_tree
    tree.nodes.clear()
    g = Graph(tree)
    surface_uv = g.out(g.node("ShaderNodeUVMap", uv_map=uv_map), "UV")
    lit = {"Light Direction": light_direction} if self_shadow else {}
    steps_inputs = {"Min Steps": min_steps, "Texel U": texel, "Texel V": texel} if tracing == "steps" else {}
    trace = g.node("ShaderNodeGroup", {"UV": surface_uv, "Depth": depth, **steps_inputs, **lit}, node_tree=tracer)
    if self_shadow and light is not None:  # the direction towards the light, world space
        from .lights import drive_light_direction

        drive_light_direction(trace.inputs["Light Direction"], light)
    if varied is not None:
        from .normals import ensure as ensure_normal_group

        normal_group = ensure_normal_group(varied, scheme=normal_scheme, world=True, uv_map=uv_map,
                                           name=f"{name} DSPatch Normal")

    def shade(traced_uv, normal, shadow, piece=None):
        """The Principled BSDF of the brick at ``traced_uv`` (and its brick node and mask);
        ``piece``: the hit piece's (brick id, mask), known already, so that its colour is read
        without classifying ``traced_uv`` (the brick node is then None)."""
        if piece is None:
            brick = g.node("ShaderNodeGroup", {"UV": traced_uv}, node_tree=bricks)
            color, mask = g.out(brick, "Color"), g.out(brick, "Mask")
        else:
            brick, (brick_id, mask) = None, piece
            color = _piece_color(g, f"{name} Brick", brick_id, mask, brick_values)
        if self_shadow:
            color = g.scale(color, shadow)
        roughness = g.math("MULTIPLY_ADD", mask, brick_roughness - mortar_roughness, mortar_roughness)
        if varied is not None:  # normals of the varied height at the traced UV
            normal = g.out(g.node("ShaderNodeGroup", {"UV": traced_uv, "Strength": depth, "Texel U": texel,
                                                      "Texel V": texel}, node_tree=normal_group), "World Normal")
        bsdf = g.node("ShaderNodeBsdfPrincipled", {"Base Color": color, "Roughness": roughness, "Normal": normal})
        return g.out(bsdf, "BSDF"), brick, mask

    traced_uv = g.out(trace, "UV")
    bsdf, brick, mask = shade(traced_uv, g.out(trace, "Normal"), g.out(trace, "Shadow"))
    if stops:
        cycles = _early_out(g, trace, stops, shade, self_shadow, bsdf)
    if camera_rays_only:
        bsdf = _camera_rays_only(g, bsdf, bricks, uv_map, brick_roughness, mortar_roughness)
        if stops:
            cycles = _camera_rays_only(g, cycles, bricks, uv_map, brick_roughness, mortar_roughness)
    if not stops:
        g.node("ShaderNodeOutputMaterial", {"Surface": bsdf})
    else:  # EEVEE compiles the one chain of stages, Cycles the branches
        g.node("ShaderNodeOutputMaterial", {"Surface": bsdf}, target="EEVEE")
        g.node("ShaderNodeOutputMaterial", {"Surface": cycles}, target="CYCLES")
    if aovs:
        for socket, aov in ((g.out(brick, "ID"), "brick_id"), (mask, "brick_mask"), (traced_uv, "traced_uv"),
                            (g.out(trace, "Height"), "traced_height")):
            aov_output(tree, socket.socket, aov)
    material["bumpkit_brick_wall"] = True
    if bake_size:
        remove_stale_bakes(name, keep=image)
    remove_stale_cone_maps(name, keep=height)
    return material


TRACINGS = ("steps", "exact")
EXACT_VIEW_DEG = 80.0  # exact_cell_steps makes every ray up to this view angle exact


def exact_tracing_refusal(brick_values, dspatch=None, target="height", height_source=None, bake_size=0):
    """Why the exact brick tracer cannot trace these options (a sentence), or "" when it can."""
    bevel = brick_values.get("bevel", 0.0)
    if bevel:
        return f"bevel={bevel!r}: the exact tracer allows only 0"
    if dspatch is not None and target == "height":
        return "a DSPatch height varies the planes; allowed is dspatch target 'normals'"
    if height_source is not None or bake_size:
        return "it traces the procedural brick only; allowed are no height_source and bake_size=0"
    return ""


def cycles_stack_refusal(tracer, cell_steps, shadow_steps, camera_rays_only=False):
    """Why Cycles' shader stack of this Blender cannot hold ``tracer`` (as
    ``compat.cycles_stack_shadow_steps``) with these options, which would render black: a sentence
    naming the parameter and its allowed values, or "" when it fits. ``shadow_steps`` 0: none."""
    from ..addon.core.brick_trace import CELL_STEPS

    fitting = compat.cycles_stack_shadow_steps(tracer, cell_steps, shadow_steps, camera_rays_only)
    if fitting == shadow_steps:
        return ""
    where = " with camera_rays_only=True" if camera_rays_only else ""
    if fitting is None:
        most = max((n for n in range(1, CELL_STEPS.max + 1)
                    if compat.cycles_stack_shadow_steps(tracer, n, 0, camera_rays_only) is not None), default=0)
        return (f"cell_steps={cell_steps}: {compat.CYCLES_STACK_REASON} for more than {most} cell steps of the exact "
                f"tracer{where}; allowed are 1 to {most}, or tracing='steps'")
    if fitting == 0:
        return (f"shadow_steps={shadow_steps}: {compat.CYCLES_STACK_REASON} for self-shadow of the exact tracer "
                f"with {cell_steps} cell steps{where}; allowed is self_shadow=False, or fewer cell_steps")
    named = {"exact brick": f"the exact tracer with {cell_steps} cell steps", "brick steps": "the step tracer",
             "heightmap": "the step tracer on a baked height"}[tracer]
    return (f"shadow_steps={shadow_steps}: {compat.CYCLES_STACK_REASON} for more self-shadow samples of "
            f"{named}{where}; allowed are 1 to {fitting}, or self_shadow=False")


def exact_cell_steps(depth, brick_values):
    """The exact tracer's built stage count: :func:`brick_trace.cell_steps_bound` at
    :data:`EXACT_VIEW_DEG`, at most the tracer's maximum (past it a ray stops at a boundary)."""
    from ..addon.core import brick_trace

    bound = brick_trace.cell_steps_bound(depth, EXACT_VIEW_DEG, brick_values)
    return min(bound, brick_trace.CELL_STEPS.max)


def _branches(camera_rays_only):
    """The Principled branches of Cycles' early-out tree: one fewer beside the Camera Rays Only BSDF."""
    return EARLY_OUT_BRANCHES - int(bool(camera_rays_only))


def early_out_stops(steps, camera_rays_only=False):
    """The stages before the last after which Cycles' shader of the exact tracer can stop
    (:func:`_early_out`): the first ones, where most rays hit, one Principled BSDF each and one
    for the last stage (:func:`_branches`); stops 0 and 1 are the tracer's shortcuts into the
    first and the second piece (``brick_trace.SHORTCUT_STOPS``)."""
    return tuple(range(0, min(_branches(camera_rays_only) - 1, steps)))


def steps_early_out_stops(max_steps, camera_rays_only=False):
    """The stops of the step tracer's early-out (``node_groups/pom.early_out_stops``)."""
    return pom_early_out_stops(max_steps, _branches(camera_rays_only))


def _early_out(g, trace, stops, shade, self_shadow, last):
    """Cycles' shader of either tracer built with ``stops`` (``pom.early_out_shader``): the brick
    shaded at each stop's hit, ``last`` the brick shaded at the tracer's own hit (after every
    stage); a shading point runs the stages up to the first stop after its hit and one shading
    of the brick. The exact tracer's stop 0 asks its quick test first (``brick_trace.QUICK_GO``)
    and "Go 0" only where that cannot tell, each with a Principled BSDF of the same hit: the
    second reads the normal normalised, so that Cycles does not merge the two (a BSDF under both
    branches would run, with "Go 0", at every shading point)."""
    from .brick_trace import QUICK_GO

    def shaded(k, normalised=False):
        piece = (g.out(trace, f"ID {k}"), g.out(trace, f"Mask {k}")) if f"ID {k}" in trace.outputs else None
        normal = g.out(trace, f"Normal {k}")
        return shade(g.out(trace, f"UV {k}"), g.normalize(normal) if normalised else normal,
                     g.out(trace, f"Shadow {k}") if self_shadow else None, piece)[0]

    if QUICK_GO not in trace.outputs or stops[:1] != (0,):
        return early_out_shader(g, trace, stops, shaded, last)
    exact = early_out_shader(g, trace, stops, lambda k: shaded(k, normalised=k == 0), last)
    return g.out(g.node("ShaderNodeMixShader", {0: g.out(trace, QUICK_GO), 1: shaded(0), 2: exact}), "Shader")


def _piece_color(g, name, brick_id, mask, brick_values):
    """The brick colour (``node_groups/brick.piece_color``) of the piece ``brick_id`` with
    ``mask``, in a group named after ``name`` with the brick's colour values built in."""
    from ..addon.core import brick as brick_core
    from .brick import piece_color

    values = {key: brick_values.get(key, brick_core.DEFAULTS[key])
              for key in ("seed", "color_variance", "brick_color", "mortar_color")}
    options = {key: list(value) if isinstance(value, (tuple, list)) else float(value) for key, value in values.items()}

    def body(sg, v):
        return {"Color": piece_color(sg, v["ID"], v["Mask"], options["seed"], options["color_variance"],
                                     tuple(options["brick_color"])[:3], tuple(options["mortar_color"])[:3])}

    return g.call(f"{name} Color", {**options, "lean": True}, body, {"ID": brick_id, "Mask": mask})["Color"]


def _variation_options(dspatch):
    return {k: v for k, v in dspatch.items() if k not in ("image", "layout", "target")}


def _camera_rays_only(g, traced, bricks, uv_map, brick_roughness, mortar_roughness):
    """The shader of ``traced`` (the traced BSDF) for camera rays, else a Principled BSDF with the
    brick's colour at the surface UV (no tracing), mixed by Light Path "Is Camera Ray". Cycles
    skips the nodes that feed only the zero-weight branch, so other rays never trace."""
    surface_uv = g.out(g.node("ShaderNodeUVMap", uv_map=uv_map), "UV")
    brick = g.node("ShaderNodeGroup", {"UV": surface_uv}, node_tree=bricks)
    plain = g.node("ShaderNodeBsdfPrincipled", {"Base Color": g.out(brick, "Color"),
                                                "Roughness": 0.5 * (brick_roughness + mortar_roughness)})
    is_camera = g.out(g.node("ShaderNodeLightPath"), "Is Camera Ray")
    return g.out(g.node("ShaderNodeMixShader", {0: is_camera, 1: g.out(plain, "BSDF"), 2: traced}), "Shader")


# ------------------------------------------------------------------------------------------
# the height baked into an image (one texture read per tracing step)

MAX_BAKE_SIZE = 4096
BAKE_KIND = "brick_height"  # the tag of a baked brick height image


def bake_signature(brick_values, size, dspatch=None):
    """The options a baked height depends on, as text (its hash names the image)."""
    from .brick import _values

    parts = {"brick": _values(brick_values), "size": size}
    if dspatch is not None:
        from .images import first_channel

        image = dspatch["image"]
        pixels = first_channel(image, param="dspatch image")
        parts["dspatch"] = {"layout": list(_layout(dspatch["layout"])), **_variation_options(dspatch),
                            "pixels": hashlib.sha1(pixels.tobytes()).hexdigest()}
    return json.dumps(parts, sort_keys=True, default=str)


def _layout(layout):
    from .dspatch_variation import check_layout

    return tuple(check_layout(layout))[:3]


def bake_height(brick_values, size, dspatch=None):
    """The brick height (with its DSPatch variation when ``dspatch`` is given, as
    :func:`build_brick_wall` takes it) at the pixel centres of a ``size``² image, (size, size)
    float32, row 0 at the top: the numpy reference of the procedural height group."""
    from ..addon.core.brick import brick_field, pixel_centre_uv, vary_bricks

    u, v = pixel_centre_uv(size, size)
    values = {k: v for k, v in brick_values.items() if k not in ("brick_color", "mortar_color")}
    field = brick_field(u, v, **values)
    if dspatch is None:
        return field["height"]
    from .images import first_channel
    from .dspatch_variation import INTENSITY, MORTAR_INTENSITY, PATCH_SEED

    columns, rows, patch = _layout(dspatch["layout"])
    heights = first_channel(dspatch["image"], param="dspatch image")
    height, _ = vary_bricks(field, heights, columns, rows, patch,
                            intensity=dspatch.get("intensity", INTENSITY.default),
                            mortar_intensity=dspatch.get("mortar_intensity", MORTAR_INTENSITY.default),
                            seed=dspatch.get("patch_seed", PATCH_SEED.default))
    return height


def baked_height_image(material_name, brick_values, size, dspatch=None):
    """The packed float image of :func:`bake_height` for these options: an image baked earlier
    for the same options is reused (found by its signature), else a new one is baked and named
    after the material and the options' hash. Images Bumpkit did not bake are never touched."""
    import bpy

    from .images import float_image
    from .tags import tag

    signature = bake_signature(brick_values, size, dspatch)
    for image in bpy.data.images:
        if image.get(TAG) == BAKE_KIND and image.get("bumpkit_signature") == signature and image.library is None:
            return image
    digest = hashlib.sha1(signature.encode()).hexdigest()[:10]
    image = tag(float_image(f"{material_name} Height {size} {digest}", bake_height(brick_values, size, dspatch)),
                BAKE_KIND)
    image["bumpkit_signature"] = signature
    image["bumpkit_material"] = material_name
    return image


def remove_stale_bakes(material_name, keep):
    """Remove this material's earlier height bakes that nothing uses any more (not ``keep``)."""
    import bpy

    for image in [i for i in bpy.data.images if i.get(TAG) == BAKE_KIND and i.get("bumpkit_material") == material_name]:
        if image != keep and image.users == 0 and image.library is None:
            bpy.data.images.remove(image)
