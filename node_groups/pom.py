# SPDX-License-Identifier: GPL-3.0-or-later
"""Heightmap tracing as a shader node group: POM and relief mapping, unrolled (thesis §3.4).

The numpy twin is :mod:`bumpkit.addon.core.pom`; its docstring states the algorithm, this
builder spells out the same operations stage by stage. Shader node trees before Blender 5.0
cannot loop, so the linear search is ``max_steps`` identical stages (from 5.0 they can be one
Repeat Zone, ``repeat_zone``, which Cycles unrolls alike); the view-dependent step count only changes
the step size, and a stage whose ray is already at or below the surface keeps its state. A
stage (like a refinement step or a shadow sample) is built once into a group that every tracer
with the same height source shares (``Graph.repeat`` and ``Graph.call``), so a rebuild stays
short at any step count.

Build-time options (each change rebuilds the group in place, see :func:`ensure`):
``max_steps`` (stages), ``refinement`` + ``refine_steps``, ``depth_units`` ("UV" or
"SCENE"), ``clamp_uv`` (silhouette alpha), ``shadow_steps`` (0 = no shadow nodes), ``lod``
(``core.LOD_MODES``: off, by camera depth, or by texel footprint, parallax and steps or the
steps alone, see :func:`_footprint_fade`),
``normal_scheme`` (``None`` = no normal nodes), ``uv_map`` (``""``: the mesh's active render
UV map, as Blender's own nodes read an empty name), ``cone_skip`` (an image of the height's cone
ratios in red: the linear search starts below the first cone step, ``core.pom`` docstring) and the
height source: a node group (Vector "UV") → (Float "Height") or an image with its interpolation.

Outputs: UV (traced), Height (ray height at the hit), Depth (below the mesh surface, depth
units), Normal (world space, unit), Shadow (1 lit .. 0), Alpha (0 where a clamped ray leaves
the tile).

Tangent frame: the Tangent node gives the unsigned U tangent T of the chosen UV map; the
sign of the bitangent (mirrored UVs) is read as :func:`.idioms.bitangent_sign` reads it and
``B = sign · (N × T)`` (not the Normal Map node's own bitangent: it leans onto the normal on
strongly stretched objects, see there).

Depth units: "UV" measures Depth in UV units (object scale does not matter); "SCENE" in
scene units along the normal, with "Tile Size U/V" the object-space length of one UV unit;
the object's stretch along T and B is read with Vector Transform nodes, so non-uniform
scale is respected (the OSL script gets both lengths from screen derivatives instead).

A frozen linear stage still reads a height: shader nodes have no branches. With
``spare_stages="freeze"`` (the default: 7 nodes a stage) it rereads its unchanged point; with
``"halve"`` (17 nodes a stage, still one height read) it reads the bracket's midpoint and
halves the bracket, so the stages a head-on ray (few adaptive steps) does not need for the
search refine its hit before the refinement stages, which are built after the last stage.
"""

import json
from typing import NamedTuple

from ..addon.core import pom as core
from .graph import REPEAT_ZONE_OPTION, Graph, Technique, add_param, add_socket, ensure_group
from .idioms import bitangent_sign

GROUP_NAME = "Bumpkit POM"
TECHNIQUE = Technique("pom", GROUP_NAME, version=2, parameters=core.PARAMS)
STAGE_GROUP_NAME = "Bumpkit POM Stage"  # the linear search's stages, shared by every tracer (Graph.repeat)
SHADOW_SAMPLE_GROUP_NAME = f"{GROUP_NAME} Shadow Sample"  # the self-shadow's samples after the first
CONE_STAGE_GROUP_NAME = "Bumpkit POM Cone Stage"  # the cone search's stages
DEPTH_UNITS = ("UV", "SCENE")
# Closest and Linear only: each has a numpy twin (core.closest_sampler, core.bilinear_sampler)
# read alike by the node group and the OSL script. Cubic (and Smart, which Cycles and EEVEE both
# run as Cubic) is a B-spline that smooths the heights rather than passing through them, and the
# OSL script would need a lookup of its own to match it in every Cycles version.
INTERPOLATIONS = ("Linear", "Closest")
INSIDE_BELOW = 0.5000000596046448  # the float32 after 0.5: x < it is x ≤ 0.5 (the silhouette's test in one node)


def check_options(max_steps, refinement, refine_steps, depth_units, shadow_steps, normal_scheme):
    core.check_steps(1, max_steps)
    core.check_refinement(refinement)
    core.check_count("refine_steps", refine_steps, core.MAX_REFINE)
    if depth_units not in DEPTH_UNITS:
        raise ValueError(f"depth_units={depth_units!r}: allowed are {', '.join(DEPTH_UNITS)}")
    core.check_count("shadow_steps", shadow_steps, core.MAX_SHADOW)
    if normal_scheme is not None:
        from ..addon.core.normals import check_scheme

        normal_scheme = check_scheme(normal_scheme)
    return normal_scheme


def check_height_source(height):
    """A height group (Vector "UV") → (Float "Height") or an image; ``ValueError`` otherwise."""
    if getattr(height, "bl_idname", None) == "ShaderNodeTree":
        from .normals import check_height_group

        return check_height_group(height)
    if type(height).__name__ == "Image":
        return height
    raise ValueError(f"height={getattr(height, 'name', height)!r}: must be an image or a shader node group "
                     "with a Vector input \"UV\" and a Float output \"Height\"")


def image_texel(image):
    """``(1 / width, 1 / height)`` of ``image``: the neighbour distance (UV units) of normals
    read from it, one texel along each axis; the Texel U/V default for an image without pixels.

    Read when a group or script node is set up, so a material follows a resized image when it
    is rebuilt (applying again, or changing any of its settings).
    """
    cols, rows = image.size
    if cols <= 0 or rows <= 0:
        return core.TEXEL_U.default, core.TEXEL_V.default
    return 1.0 / cols, 1.0 / rows


def check_uv_map(obj, uv_map):
    """``ValueError`` unless mesh object ``obj`` has the UV map ``uv_map`` (else tracing is flat);
    ``""`` (the default map of Blender's Tangent, Normal Map and UV Map nodes: the mesh's active
    render UV map) needs any UV map."""
    layers = getattr(getattr(obj, "data", None), "uv_layers", None)
    if layers is None:
        raise ValueError(f"object={obj.name!r}: is not a mesh with UV maps")
    if uv_map == "" and not len(layers):
        raise ValueError(f"uv_map='': object {obj.name!r} has no UV map at all")
    if uv_map != "" and uv_map not in layers:
        names = ", ".join(repr(layer.name) for layer in layers) or "none"
        raise ValueError(f"uv_map={uv_map!r}: object {obj.name!r} has no such UV map (it has {names})")
    return uv_map


def _height_source(height, interpolation, clamp_uv, search="linear"):
    if getattr(height, "bl_idname", None) == "ShaderNodeTree":
        if search == "cone":
            raise ValueError(f"height={height.name!r} with search='cone': allowed is a cone map image "
                             "(height in red, cone ratios in green: core.cone.cone_map)")
        return height
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation={interpolation!r}: allowed are {', '.join(INTERPOLATIONS)}")
    extension = "EXTEND" if clamp_uv else "REPEAT"
    if search == "cone":
        return cone_map_group(height, interpolation=interpolation, extension=extension)
    from .normals import image_height_group

    return image_height_group(height, interpolation=interpolation, extension=extension)


def cone_map_group(image, *, interpolation="Linear", extension="REPEAT"):
    """A height source group (Vector "UV") → (Float "Height", Float "Cone") reading a cone map
    image: the height in red, the cone ratio (``core.cone``) in green, one Image Texture read."""
    options = {"image": image.name, "interpolation": interpolation, "extension": extension, "cone": 1}

    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
        add_socket(tree, "Cone", "OUTPUT", "NodeSocketFloat")
        g = Graph(tree)
        color = g.image(image, g.input("UV"), interpolation=interpolation, extension=extension)
        g.output("Height", color.x)
        g.output("Cone", color.y)

    return ensure_group(f"Bumpkit Cones {image.name}", options, build)


CONE_MAP_KIND = "cone_map"  # the tag of a cone map image baked from a height image


def cone_map_image(height, *, wrap=True, owner="", kind="conservative"):
    """The packed float cone map of the height image ``height`` (its first channel in red, the
    cone ratios of ``core.cone`` of ``kind`` in green), baked by numpy: an earlier bake of the same
    pixels and options is reused (found by its signature, a hash of both), else a new one is made, tagged
    and marked as ``owner``'s (a material name, for :func:`remove_stale_cone_maps`). ``wrap``:
    the height tiles (REPEAT), else it ends at the tile (EXTEND)."""
    import hashlib

    import bpy
    import numpy as np

    from ..addon.core.cone import check_kind, cone_map
    from .images import first_channel, float_image
    from .tags import TAG, tag

    check_kind(kind)
    pixels = first_channel(height, param="Height Image")
    options = repr((pixels.shape, bool(wrap), "cone map 1", kind)).encode()
    signature = hashlib.sha1(pixels.tobytes() + options).hexdigest()
    for image in bpy.data.images:
        if image.get(TAG) == CONE_MAP_KIND and image.get("bumpkit_signature") == signature and image.library is None:
            return image
    packed = cone_map(pixels, wrap=wrap, param=f"Height Image {height.name!r}", kind=kind)
    rgb = np.concatenate([packed, np.zeros_like(packed[..., :1])], -1)
    # names fit Blender 4.2's 63 bytes, the reader group's ("Bumpkit Cones …") included
    image = tag(float_image(f"{height.name[:30]} Cones {signature[:10]}", rgb), CONE_MAP_KIND)
    image["bumpkit_signature"] = signature
    image["bumpkit_material"] = owner
    return image


def remove_stale_cone_maps(owner, keep=None):
    """Remove ``owner``'s cone maps other than ``keep`` that no material uses any more, with the
    Bumpkit node groups left over from reading them (unused, in rounds: a removed group frees
    the groups inside it); only data Bumpkit made is touched."""
    import bpy

    from .tags import TAG

    stale = {i.name for i in bpy.data.images if i.get(TAG) == CONE_MAP_KIND and i.get("bumpkit_material") == owner
             and i != keep and i.library is None}
    remove_unused_images(stale)


def remove_unused_images(names):
    """Remove the images ``names`` that nothing uses once the Bumpkit node groups left over from
    reading them are gone (unused, in rounds: a removed group frees the groups inside it); groups
    and images still in use stay."""
    import bpy

    from .tags import is_tagged

    stale = set(names)
    if not stale:
        return
    readers = set()  # names of Bumpkit groups that read a stale image, directly or nested
    while True:
        found = {g.name for g in bpy.data.node_groups if is_tagged(g) and g.library is None and g.name not in readers
                 and any(getattr(getattr(node, "image", None), "name", None) in stale
                         or getattr(getattr(node, "node_tree", None), "name", None) in readers for node in g.nodes)}
        if not found:
            break
        readers |= found
    while True:  # the unused ones go, outermost first: each removal can leave the ones inside unused
        unused = [g for g in bpy.data.node_groups if g.name in readers and g.users == 0]
        if not unused:
            break
        for group in unused:
            bpy.data.node_groups.remove(group)
    for name in stale:
        image = bpy.data.images[name]
        if image.users == 0:
            bpy.data.images.remove(image)


def _interface(tree, *, depth_units, shadow_steps, lod, normal_scheme):
    add_socket(tree, "UV", "INPUT", "NodeSocketVector", description="surface UV of the chosen UV map")
    for param in (core.DEPTH, core.REFERENCE, core.MIN_STEPS):
        add_param(tree, param)
    if depth_units == "SCENE" or lod.startswith("footprint"):  # the footprint needs a UV unit's world length
        add_param(tree, core.TILE_U)
        add_param(tree, core.TILE_V)
    if shadow_steps:
        add_socket(tree, "Light Direction", "INPUT", "NodeSocketVector", default=(0.0, 0.0, 1.0),
                   description="world-space direction towards the light")
        add_param(tree, core.SHARPNESS)
    if lod == "depth":
        add_param(tree, core.LOD_START)
        add_param(tree, core.LOD_LENGTH)
    if lod.startswith("footprint"):
        for param in (core.LOD_TEXELS, core.LOD_FOOTPRINT_START, core.LOD_FOOTPRINT_LENGTH, core.LOD_PIXEL_SIZE):
            add_param(tree, param)
    if normal_scheme is not None:
        add_param(tree, core.TEXEL_U)
        add_param(tree, core.TEXEL_V)
    add_socket(tree, "UV", "OUTPUT", "NodeSocketVector", description="traced UV")
    add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat", description="ray height at the hit (1 top, 0 deepest)")
    add_socket(tree, "Depth", "OUTPUT", "NodeSocketFloat", description="depth of the hit below the mesh surface")
    if normal_scheme is not None:
        add_socket(tree, "Normal", "OUTPUT", "NodeSocketVector", description="world-space normal at the hit")
    add_socket(tree, "Shadow", "OUTPUT", "NodeSocketFloat", description="1 lit, 0 in the relief's shadow")
    add_socket(tree, "Alpha", "OUTPUT", "NodeSocketFloat", description="0 where a clamped ray leaves the tile")


def _tangent_frame(g, uv_map):
    """World-space T, signed B, N and the view vector towards the eye (all S vectors)."""
    tangent = g.node("ShaderNodeTangent", direction_type="UV_MAP", uv_map=uv_map, label="Tangent")
    t = g.out(tangent, "Tangent")
    geometry = g.node("ShaderNodeNewGeometry", label="Geometry")
    n = g.out(geometry, "Normal")
    nxt = g.cross(n, t)
    return t, g.scale(nxt, bitangent_sign(g, nxt, uv_map)), n, g.out(geometry, "Incoming")


def _to_tangent(g, vector, t, b, n):
    return g.combine(g.dot(vector, t), g.dot(vector, b), g.dot(vector, n))


class _View(NamedTuple):
    """The tangent-space view as the dot products of its x and y (no Combine and Separate between
    them) and its z clamped to ``Z_MIN`` once, for the parallax, the step count and the footprint."""
    x: object
    y: object
    z_clamped: object


def _view_in_tangent(g, view, t, b, n):
    z = g.dot(view, n)
    return _View(g.dot(view, t), g.dot(view, b), g.max(z, core.Z_MIN))


def _parallax(g, direction, depth, tile):
    """Mirror of ``core.parallax``: depth · d.xy / max(d.z, Z_MIN) / tile (tile = None: UV units),
    with depth / max(d.z, Z_MIN) formed once (``direction``: an S vector or a :class:`_View`)."""
    if isinstance(direction, _View):
        dx, dy, z = direction
    else:
        dx, dy, dz = g.separate(direction)
        z = g.max(dz, core.Z_MIN)
    reach = depth / z
    du, dv = dx * reach, dy * reach
    if tile is not None:
        du, dv = du / tile[0], dv / tile[1]
    return g.combine(du, dv, 0.0)


def _sampler(g, source, clamp_uv, outputs=("Height",)):
    """``sample(uv)`` built into ``g``: the height at ``uv`` (or the tuple of ``outputs`` of one
    read), clamped to the tile with ``clamp_uv``."""

    def sample(uv):
        if clamp_uv:
            uv = _clamp_to_tile(g, uv)
        node = g.node("ShaderNodeGroup", [uv], node_tree=source, label="Height")
        values = tuple(g.out(node, name) for name in outputs)
        return values if len(outputs) > 1 else values[0]

    return sample


def _clamp_to_tile(g, uv):
    return g.vmath("MAXIMUM", g.vmath("MINIMUM", uv, (1.0, 1.0, 1.0)), (0.0, 0.0, 0.0))


def _ray(g, p, ref, uv0):
    """``at(h)`` built into ``g``: the UV where the ray is at height ``h``, ``uv0 + p·(h - ref)``."""
    return lambda h: g.vmath("MULTIPLY_ADD", p, h - ref, uv0)


class _Reads:
    """How the tracer reads heights along its ray: ``sample(uv)`` and ``at(h)`` (the UV where the
    ray is at height h) in the tracer's graph, or in a step group's with :meth:`in_step`."""

    def __init__(self, g, source, clamp_uv, p, ref, uv0):
        self.source, self.clamp_uv = source, clamp_uv
        self.options = {"height": source.name, "clamp_uv": bool(clamp_uv)}  # what a step group's reads depend on
        self.ray = {"p": p, "ref": ref, "uv0": uv0}
        self.sample, self.at = _sampler(g, source, clamp_uv), _ray(g, p, ref, uv0)
        self.sample_with_cone = _sampler(g, source, clamp_uv, ("Height", "Cone"))
        self.step_keep = None  # footprint LOD: 1 - fade scales the step count (build)
        self.cone_skip = None  # the cone ratios' source: the linear search starts below the cone steps (build)
        self.cone_skip_steps = 1

    def in_step(self, sg, shared, outputs=("Height",)):
        return _sampler(sg, self.source, self.clamp_uv, outputs), _ray(sg, shared["p"], shared["ref"], shared["uv0"])


def _scene_tile(g, t, b):
    """World length of one UV unit along T and B: tile size × the object's stretch along each."""
    def stretch(axis):
        node = g.node("ShaderNodeVectorTransform", {"Vector": axis}, vector_type="VECTOR",
                      convert_from="WORLD", convert_to="OBJECT")
        return g.length(g.out(node))

    return g.input(core.TILE_U.name) / stretch(t), g.input(core.TILE_V.name) / stretch(b)


def _lod_fade(g, measure, start, length):
    """Mirror of ``core.lod_fade``: 0 before ``start``, 1 after ``start + length`` (params)."""
    return g.math("DIVIDE", measure - g.input(start.name), g.max(g.input(length.name), 1e-6), clamp=True)


def _camera_depth(g):
    return g.out(g.node("ShaderNodeCameraData", label="Camera"), "View Z Depth")


def _footprint_fade(g, e, tile):
    """The fade of footprint LOD (mirror of ``core.texel_footprint`` and ``core.lod_fade``).

    Shader nodes have no UV derivatives, so the footprint is rebuilt from what they have: the
    camera depth (Camera Data) times LOD Pixel Size (a pixel's width at depth 1, from the camera's
    lens and the render resolution: :func:`drive_pixel_size`) is the pixel's width at the
    surface, the slant of the view 1 / max(view z, Z_MIN) stretches it along the surface, and the
    world length of one UV unit (``tile``, the shorter of U and V) over LOD Texels is a texel's.
    An orthographic camera has no such depth law: its footprint is not followed.
    """
    slant = e.z_clamped
    world = _camera_depth(g) * g.input(core.LOD_PIXEL_SIZE.name) / slant
    texels = world / g.min(tile[0], tile[1]) * g.input(core.LOD_TEXELS.name)
    return _lod_fade(g, texels, core.LOD_FOOTPRINT_START, core.LOD_FOOTPRINT_LENGTH)


PIXEL_SIZE_EXPRESSION = "2 * tan(angle / 2) / (max(width, height) * percent / 100)"


def drive_pixel_size(node, scene):
    """Drive the "LOD Pixel Size" input of the tracer's Group ``node`` from ``scene``'s camera
    (whichever object is the scene camera when the driver runs) and render size:
    2·tan(fov/2) / pixels across the sensor-fit side (``PIXEL_SIZE_EXPRESSION``, a simple
    expression, so it runs without Python scripts allowed). Sensor fit Auto or Horizontal with
    the wider side horizontal; a perspective camera. Returns the driver's F-Curve."""
    fcurve = node.inputs[core.LOD_PIXEL_SIZE.name].driver_add("default_value")
    driver = fcurve.driver
    driver.type = "SCRIPTED"
    for name, path in (("angle", "camera.data.angle"), ("width", "render.resolution_x"),
                       ("height", "render.resolution_y"), ("percent", "render.resolution_percentage")):
        variable = driver.variables.new()
        variable.name, variable.type = name, "SINGLE_PROP"
        variable.targets[0].id_type = "SCENE"
        variable.targets[0].id = scene
        variable.targets[0].data_path = path
    driver.expression = PIXEL_SIZE_EXPRESSION
    return fcurve


def pixel_size(camera, scene):
    """What :func:`drive_pixel_size`'s driver computes, for ``camera`` (its data) and ``scene``."""
    import math

    render = scene.render
    return 2 * math.tan(camera.data.angle / 2) / (max(render.resolution_x, render.resolution_y)
                                                    * render.resolution_percentage / 100)


def _step_size(g, e, max_steps, keep=None):
    """Δ = 1/n with the step count by view angle: round(max + (min - max)·z), clamped to [min, max];
    ``keep`` (footprint LOD's 1 - fade): n scaled by it, rounded, at least 1 (``core.step_count``).

    The clamp to [min, max] is built into the rounding: with min ≤ max and Z_MIN ≤ z ≤ 1 (a unit
    view, up to roundings of 1e-7) the rounded count already lies in [min, max]."""
    min_steps = g.min(g.max(g.input(core.MIN_STEPS.name), 1.0), float(max_steps))
    count = g.floor(g.math("MULTIPLY_ADD", min_steps - float(max_steps), e.z_clamped, max_steps + 0.5))
    if keep is not None:
        count = g.max(g.floor(g.math("MULTIPLY_ADD", count, keep, 0.5)), 1.0)
    return 1.0 / count


def _cone_search(g, reads, e, p, max_steps, stops=()):
    """The cone search (core docstring): ``max_steps`` stages from h = 1, each dropping by
    max(c·f / (c + s), CONE_MIN_STEP·Δ) while above the surface. Returns b, f(b), the last drop w
    and ``None`` (no UV carried); with ``stops``, a list of these after each stage k of ``stops``
    and, last, after every stage (a frozen cone stage, too, keeps its state exactly)."""
    least = _step_size(g, e, max_steps, reads.step_keep) * core.CONE_MIN_STEP
    h = g.value(1.0, label="h = 1")
    height, cone = reads.sample_with_cone(reads.at(h))

    def stage(sg, state, shared):
        # the drop negated, -max(c·f / (c + s), least), in four nodes: -(c + s) = c·(-1) - s is
        # exact, so the quotient is exactly numpy's; the cones are positive (core.cone.CONE_FLOOR)
        # and Blender's divide is safe, so no guard
        sample, at = reads.in_step(sg, shared, ("Height", "Cone"))
        h, f, c = state["h"], state["f"], state["c"]
        go = sg.greater(f, 0.0)
        minus_drop = sg.min(c * f / sg.math("MULTIPLY_ADD", c, -1.0, shared["minus_s"]), shared["minus_least"])
        below = sg.max(sg.math("MULTIPLY_ADD", go, minus_drop, h), 0.0)
        height, cone = sample(at(below))
        # the last drop: h - below while searching (w - 1 < it), kept once frozen (h - below = 0)
        return {"h": below, "f": below - height, "c": cone, "w": sg.max(h - below, state["w"] - go)}

    searched, done, brackets = {"h": h, "f": h - height, "c": cone, "w": least}, 0, []
    shared = {**reads.ray, "minus_s": -g.length(p), "minus_least": -least}
    for k in (*stops, max_steps):
        searched = g.repeat(k - done, CONE_STAGE_GROUP_NAME, reads.options, stage,
                            state={key: searched[key] for key in ("h", "f", "c", "w")}, shared=shared)
        done = k
        brackets.append((searched["h"], searched["f"], searched["w"], None))
    return brackets if stops else brackets[-1]


def _linear_search(g, reads, e, max_steps, spare_stages, stops=()):
    """The linear search: ``max_steps`` stages from h = 1 down by Δ while above the surface.

    Returns the bracket's lower end b, f(b), the bracket width w and the UV at b (``None``
    when the stages do not carry it); with ``stops`` (``spare_stages`` "freeze"), a list of
    these after each stage k of ``stops`` and, last, after every stage. A frozen stage keeps its
    state exactly, so the bracket after stage k of a ray that has hit is the final one.
    """
    delta = _step_size(g, e, max_steps, reads.step_keep)
    minus_delta = -delta if spare_stages == "freeze" else None

    h = g.value(1.0, label="h = 1")
    if not reads.cone_skip:
        f = h - reads.sample(reads.at(h))
    else:  # start below the cone steps from the top, on the search's grid (core docstring)
        height_at, cone_at = (_sampler(g, source, False) for source in (reads.source, reads.cone_skip))
        s, start, drops = g.length(reads.ray["p"]), h, None
        for step in range(reads.cone_skip_steps):
            if step:  # the next step starts where the last one ends
                start = 1.0 - drops
            point = reads.at(start)
            point = _clamp_to_tile(g, point) if reads.clamp_uv else point  # one clamp for both reads
            f_start, cone = start - height_at(point), cone_at(point)
            f = f_start if step == 0 else f  # the stages go on from f at h = 1 (> 0 whenever they skip)
            drop = g.max(cone * f_start / (cone + s), 0.0)
            drops = drop if drops is None else drops + drop
        h = g.math("MULTIPLY_ADD", g.floor(drops / delta), minus_delta, 1.0)
    w = delta

    def stage(sg, state, shared):  # one stage per step; frozen (or halving, core docstring) once f ≤ 0
        sample, at = reads.in_step(sg, shared)
        h, f = state["h"], state["f"]
        go = sg.greater(f, 0.0)
        if spare_stages == "halve":
            half = state["w"] * 0.5
            probe = sg.max(h + half * sg.math("MULTIPLY_ADD", go, -3.0, 1.0), 0.0)  # h - Δ or b + w/2
            f_probe = probe - sample(at(probe))
            keep = sg.greater(sg.greater(f_probe, 0.0), go)  # frozen and the midpoint above: b stays
            return {"h": sg.math("MULTIPLY_ADD", keep, h - probe, probe),
                    "f": sg.math("MULTIPLY_ADD", keep, f - f_probe, f_probe),
                    "w": sg.math("MULTIPLY_ADD", go, half, half)}
        h = sg.max(sg.math("MULTIPLY_ADD", go, shared["minus_delta"], h), 0.0)
        uv = at(h)
        return {"h": h, "f": h - sample(uv), "uv": uv}

    halve = spare_stages == "halve"
    searched, done, brackets = {"h": h, "f": f, **({"w": w} if halve else {})}, 0, []
    for k in (*stops, max_steps):
        searched = g.repeat(k - done, STAGE_GROUP_NAME, {"spare_stages": spare_stages, **reads.options}, stage,
                            state={key: searched[key] for key in ("h", "f", "w") if key in searched},
                            shared={**reads.ray, **({} if halve else {"minus_delta": minus_delta})})
        done = k
        brackets.append((searched["h"], searched["f"], searched.get("w", w), searched.get("uv")))
    return brackets if stops else brackets[-1]


def _refine(g, reads, refinement, refine_steps, hit_b, f_b, w, uv):
    """The hit inside the bracket [b, min(b + w, 1)] and its UV, by ``refinement``."""
    if refinement == "none":
        return hit_b, (uv if uv is not None else reads.at(hit_b))
    if refinement == "binary":
        a = g.min(hit_b + w, 1.0)
        c, w = (a + hit_b) * 0.5, (a - hit_b) * 0.5

        def halving(sg, state, shared):
            sample, at = reads.in_step(sg, shared)
            c, w = state["c"], state["w"] * 0.5
            above = sg.greater(c - sample(at(c)), 0.0)
            return {"c": c + w * sg.math("MULTIPLY_ADD", above, -2.0, 1.0), "w": w}

        hit = g.repeat(refine_steps, f"{GROUP_NAME} Halving", reads.options, halving, state={"c": c, "w": w},
                       shared=reads.ray)["c"]
        return hit, reads.at(hit)
    a = g.min(hit_b + w, 1.0)
    f_a = a - reads.sample(reads.at(a))

    def secant(sg, state, shared):
        sample, at = reads.in_step(sg, shared)
        a, f_a, hit_b, f_b = state["a"], state["f_a"], state["b"], state["f_b"]
        m = _secant_point(sg, a, f_a, hit_b, f_b)
        f_m = m - sample(at(m))
        above = sg.greater(f_m, 0.0)

        def pick(x_above, x_below):  # a Mix node with factor 0 or 1 is exact: (1 - t)·x + t·y
            return sg.mix(above, x_below, x_above)

        return {"a": pick(m, a), "f_a": pick(f_m, f_a), "b": pick(hit_b, m), "f_b": pick(f_b, f_m)}

    refined = g.repeat(refine_steps if refinement == "secant" else 0, f"{GROUP_NAME} Secant", reads.options, secant,
                       state={"a": a, "f_a": f_a, "b": hit_b, "f_b": f_b}, shared=reads.ray)
    hit = _secant_point(g, refined["a"], refined["f_a"], refined["b"], refined["f_b"])  # POM: interpolate f
    return hit, reads.at(hit)


def _secant_point(g, a, f_a, b, f_b):
    """Where the line through (a, f_a) and (b, f_b) crosses f = 0, within the bracket
    (``core.pom.secant_point``): one Map Range node of 0 from [f_a, f_b] onto [a, b], clamped
    (Cycles adds the clamp as a node of its own)."""
    node = g.node("ShaderNodeMapRange", {0: 0.0, 1: f_a, 2: f_b, 3: a, 4: b}, data_type="FLOAT",
                  interpolation_type="LINEAR", clamp=True)
    return g.out(node, "Result")


def _silhouette_alpha(g, uv_hit):
    """0 where the traced UV left the 0..1 tile, else 1."""
    off = g.vmath("ABSOLUTE", uv_hit - (0.5, 0.5, 0.5))
    ox, oy, _ = g.separate(off)
    return g.less(g.max(ox, oy), INSIDE_BELOW)  # max ≤ 0.5


def _self_shadow(g, reads, frame, depth, tile, uv_hit, hit, shadow_steps, get=None):
    """The shadow factor towards Light Direction: the worst weighted penetration of the light
    ray into the relief over ``shadow_steps`` samples from the hit (core.shadow_weights).
    ``get(name)``: the tracer's input ``name`` (default ``g.input``). The samples after the first
    are one step group (``SHADOW_SAMPLE_GROUP_NAME``) that counts its sample j, repeated: unrolled
    groups, or a Repeat Zone where ``g`` zones it (:func:`zone_shadows`)."""
    t, b, n = frame
    get = get or g.input
    source, clamp_uv = reads.source, reads.clamp_uv
    light = _to_tangent(g, get("Light Direction"), t, b, n)
    unit = g.normalize(light)
    q = _parallax(g, unit, depth, tile)
    rise = 1.0 - hit
    sharp = get(core.SHARPNESS.name)

    def blocker(sg, sample, v):  # the weighted penetration of the light ray at one sample
        up = v["rise"] * v["fraction"]
        return (sample(sg.vmath("MULTIPLY_ADD", v["q"], up, v["uv_hit"])) - (v["hit"] + up)) * v["sharp"] * v["weight"]

    def deeper(sg, state, v):  # sample j ≥ 2: its fraction j/S and weight (S - j + 1)/S from j, exact
        j, steps = state["j"], v["steps"]
        constants = {"fraction": sg.math("DIVIDE", j, steps), "weight": sg.math("DIVIDE", v["steps_after"] - j, steps)}
        worst = sg.max(state["worst"], blocker(sg, _sampler(sg, source, clamp_uv), {**v, **constants}))
        return {"worst": worst, "j": j + 1.0}

    def march(sg, along):  # the first sample, then one step group repeated (a zone with repeat_zone)
        first = {"fraction": float(1 / shadow_steps), "weight": float(core.shadow_weights(shadow_steps)[0])}
        worst = blocker(sg, _sampler(sg, source, clamp_uv), {**along, **first})
        counts = {"steps": float(shadow_steps), "steps_after": float(shadow_steps + 1)}
        return {"worst": sg.repeat(shadow_steps - 1, SHADOW_SAMPLE_GROUP_NAME, reads.options, deeper,
                                   state={"worst": worst, "j": 2.0}, shared={**along, **counts})["worst"]}

    along = {"q": q, "uv_hit": uv_hit, "hit": hit, "rise": rise, "sharp": sharp}
    worst = g.call(f"{GROUP_NAME} Shadow", {"shadow_steps": shadow_steps, **reads.options}, march, along)["worst"]
    lit = g.greater(unit.z, 0.0)
    return (1.0 - g.clamp(worst)) * lit


def _hit_normal(g, reads, frame, depth, tile, uv_hit, normal_scheme, get=None):
    """The world normal of the height field at the hit (mirror of ``core.hit_normal``);
    ``get`` as :func:`_self_shadow`."""
    from .normals import normal_from_height

    t, b, n = frame
    get = get or g.input
    texel, read = (get(core.TEXEL_U.name), get(core.TEXEL_V.name)), reads.sample
    strength = depth
    if tile is not None:  # normal in units of lu: V neighbours placed lv / lu further (core.hit_normal)
        strength = depth / tile[0]
        texel = (texel[0], texel[1] * (tile[1] / tile[0]))
        squeeze = g.combine(1.0, tile[0] / tile[1], 0.0)

        def read(q):
            return reads.sample(g.vmath("MULTIPLY_ADD", q - uv_hit, squeeze, uv_hit))

    local = normal_from_height(g, read, uv_hit, scheme=normal_scheme, texel=texel, strength=strength)
    lx, ly, lz = g.separate(local)
    return g.normalize(g.scale(t, lx) + g.scale(b, ly) + g.scale(n, lz))


def check_rising_stops(stops, lowest, limit, limit_name):
    """``stops`` as a tuple; refused unless rising whole numbers from ``lowest`` to below ``limit``."""
    stops = list(stops)
    if not (all(isinstance(k, int) and not isinstance(k, bool) and lowest <= k < limit for k in stops)
            and stops == sorted(set(stops))):
        raise ValueError(f"stops={stops!r}: allowed are rising whole numbers {lowest} to {limit - 1} "
                         f"(below {limit_name})")
    return tuple(stops)


def check_stops(stops, max_steps, spare_stages="freeze"):
    """Refuse ``stops`` that are not rising whole numbers from 1 to below ``max_steps``, or that
    come with spare stages other than frozen ones (either search)."""
    stops = check_rising_stops(stops, 1, max_steps, "max_steps")
    if stops and spare_stages != "freeze":
        raise ValueError(f"stops={list(stops)!r} with spare_stages={spare_stages!r}: allowed only with spare_stages 'freeze'")
    return stops


def _stop_outputs(k, shadow_steps, normal_scheme):
    """The outputs after stage ``k`` of ``stops``: (name, socket type, description)."""
    outputs = [(f"Go {k}", "NodeSocketFloat", "1 while the ray has not hit"),
               (f"UV {k}", "NodeSocketVector", "traced UV"),
               (f"Height {k}", "NodeSocketFloat", "ray height at the hit"),
               (f"Alpha {k}", "NodeSocketFloat", "0 where a clamped ray leaves the tile")]
    if normal_scheme is not None:
        outputs.append((f"Normal {k}", "NodeSocketVector", "world-space normal at the hit"))
    if shadow_steps:
        outputs.append((f"Shadow {k}", "NodeSocketFloat", "1 lit, 0 in the relief's shadow"))
    return [(name, kind, f"{description}, as it stands after stage {k}") for name, kind, description in outputs]


def build(tree, height, *, max_steps=32, refinement="pom", refine_steps=4, depth_units="UV",
          clamp_uv=False, shadow_steps=0, lod=False, normal_scheme=None, uv_map="UVMap",
          interpolation="Linear", spare_stages="freeze", search="linear", stops=(), repeat_zone=False,
          cone_skip=None, cone_skip_steps=1):
    """Fill ``tree`` with the tracer for these options (see the module docstring).

    ``repeat_zone`` (Blender 5.0+, the linear search): the linear search's stages (each run of
    them between stops) as one Repeat Zone around one call of the stage group instead of the
    unrolled groups, and the self-shadow samples after the first as one more (:func:`zone_shadows`);
    the same image (Cycles unrolls the zone), measured in docs/tracing.md.

    ``stops`` (rising stage numbers below ``max_steps``; frozen spare stages, either search):
    besides the outputs after the last stage, "Go k" (1 while the ray has not hit after stage k)
    and the hit refined from the bracket as it stands after stage k ("UV k", "Height k", "Alpha
    k", "Normal k", "Shadow k"), so that Cycles can skip the later stages of a ray that has hit
    (:func:`early_out_shader`). ``cone_skip`` (linear search, frozen spare stages): an image of
    the cone ratios of ``height`` in its red channel (``core.cone.cone_ratios``, read with the
    height's interpolation; one channel keeps it small): the search starts below the first cone step
    read at the top (``core.pom`` docstring), so a ray has hit stages sooner and an early-out tree
    runs fewer; ``cone_skip_steps`` 2 takes a second cone step from where the first ends (two more
    reads; it pays where the relief lets the cones reach far, docs/tracing.md)."""
    normal_scheme = check_options(max_steps, refinement, refine_steps, depth_units, shadow_steps, normal_scheme)
    core.check_spare_stages(spare_stages)
    _check_search(search, spare_stages)
    cone_skip_steps = _check_cone_skip(cone_skip, search, spare_stages, cone_skip_steps)
    stops = check_stops(stops, max_steps, spare_stages)
    repeat_zone = check_repeat_zone(repeat_zone, search)
    lod = core.check_lod(lod)
    source = _height_source(check_height_source(height), interpolation, clamp_uv, search)
    _interface(tree, depth_units=depth_units, shadow_steps=shadow_steps, lod=lod, normal_scheme=normal_scheme)
    for k in stops:
        for name, kind, description in _stop_outputs(k, shadow_steps, normal_scheme):
            add_socket(tree, name, "OUTPUT", kind, description=description)
    g = Graph(tree)
    if repeat_zone:
        g.zone_loops.add(STAGE_GROUP_NAME)
        zone_shadows(g)
    uv0, depth, ref = g.input("UV"), g.input(core.DEPTH.name), g.input(core.REFERENCE.name)

    # the view ray in tangent space and its parallax p (UV per unit of height)
    t, b, n, view = _tangent_frame(g, uv_map)
    e = _view_in_tangent(g, view, t, b, n)
    tile = _scene_tile(g, t, b) if depth_units == "SCENE" else None
    p = _parallax(g, e, depth, tile)
    keep = None
    if lod == "depth":
        keep = 1.0 - _lod_fade(g, _camera_depth(g), core.LOD_START, core.LOD_LENGTH)
    elif lod.startswith("footprint"):
        keep = 1.0 - _footprint_fade(g, e, tile or _scene_tile(g, t, b))
    if keep is not None and lod != "footprint steps":
        p = g.scale(p, keep)
    reads = _Reads(g, source, clamp_uv, p, ref, uv0)
    reads.cone_skip = _height_source(cone_skip, interpolation, clamp_uv) if cone_skip else None
    reads.cone_skip_steps = cone_skip_steps
    if lod.startswith("footprint"):
        reads.step_keep = keep

    # search, refine, then what the hit shows
    def hit_outputs(hg, reads, bracket, frame, depth, tile, get=None):  # of the hit refined in one bracket
        hit, uv_hit = _refine(hg, reads, refinement, refine_steps, *bracket)
        shown = {"UV": uv_hit, "Height": hit, "Alpha": _silhouette_alpha(hg, uv_hit) if clamp_uv else 1.0}
        if shadow_steps:
            shown["Shadow"] = _self_shadow(hg, reads, frame, depth, tile, uv_hit, hit, shadow_steps, get)
        if normal_scheme is not None:
            shown["Normal"] = _hit_normal(hg, reads, frame, depth, tile, uv_hit, normal_scheme, get)
        return shown

    inputs = [name for name in ("Light Direction", core.SHARPNESS.name) if shadow_steps] + \
        [name for name in (core.TEXEL_U.name, core.TEXEL_V.name) if normal_scheme is not None]
    frame = (t, b, n)

    def called(hg, v):  # hit_outputs as one group that every stop calls: a rebuild stays short
        return hit_outputs(hg, _Reads(hg, source, clamp_uv, v["p"], v["ref"], v["uv0"]), (v["h"], v["f"], v["w"], None),
                           (v["t"], v["b"], v["n"]), v["depth"], (v["tile_u"], v["tile_v"]) if tile else None,
                           lambda name: v[name])

    def shown(bracket, suffix=""):
        if stops:
            values = {"h": bracket[0], "f": bracket[1], "w": bracket[2], "p": p, "ref": ref, "uv0": uv0, "t": t,
                      "b": b, "n": n, "depth": depth, **({"tile_u": tile[0], "tile_v": tile[1]} if tile else {}),
                      **{name: g.input(name) for name in inputs}}
            options = {**reads.options, "refinement": refinement, "refine_steps": refine_steps,
                       "shadow_steps": shadow_steps, "normal_scheme": normal_scheme, "tile": bool(tile)}
            outputs = g.call(f"{GROUP_NAME} Hit", options, called, values)
        else:
            outputs = hit_outputs(g, reads, bracket, frame, depth, tile)
        for name, value in outputs.items():
            g.output(f"{name}{suffix}", value)
        return outputs["Height"]

    if search == "cone":
        brackets = _cone_search(g, reads, e, p, max_steps, stops) if stops else [_cone_search(g, reads, e, p, max_steps)]
    else:
        brackets = _linear_search(g, reads, e, max_steps, spare_stages, stops) if stops else \
            [_linear_search(g, reads, e, max_steps, spare_stages)]
    for k, bracket in zip(stops, brackets):
        g.output(f"Go {k}", g.greater(bracket[1], 0.0))
        shown(bracket, f" {k}")
    hit = shown(brackets[-1])
    g.output("Depth", (ref - hit) * depth)
    if not shadow_steps:
        g.output("Shadow", 1.0)
    return tree


def ensure(height=None, *, name=None, max_steps=32, refinement="pom", refine_steps=4,
           depth_units="UV", clamp_uv=False, shadow_steps=0, lod=False, normal_scheme=None,
           uv_map="UVMap", interpolation="Linear", spare_stages="freeze", search="linear", stops=(),
           repeat_zone=False, cone_skip=None, cone_skip_steps=1):
    """The node group ``name`` (default "Bumpkit POM") tracing ``height`` (default: the demo
    relief) for these options: reused when unchanged, rebuilt in place otherwise. ``search``
    "cone" needs a cone map image as ``height`` (:func:`cone_map_group`); ``stops``,
    ``repeat_zone``, ``cone_skip`` (an image of cone ratios) and ``cone_skip_steps`` as :func:`build`."""
    height = demo_height_group() if height is None else height
    check_height_source(height)
    lod = core.check_lod(lod)
    core.check_spare_stages(spare_stages)
    _check_search(search, spare_stages)
    cone_skip_steps = _check_cone_skip(cone_skip, search, spare_stages, cone_skip_steps)
    stops = check_stops(stops, max_steps, spare_stages)
    repeat_zone = check_repeat_zone(repeat_zone, search)
    if search == "cone" and getattr(height, "bl_idname", None) == "ShaderNodeTree":
        _height_source(height, interpolation, clamp_uv, search)  # refuses a group before anything is built
    normal_scheme = check_options(max_steps, refinement, refine_steps, depth_units, shadow_steps, normal_scheme)
    options = dict(height=height.name, height_kind=type(height).__name__, max_steps=max_steps,
                   refinement=refinement, refine_steps=refine_steps if refinement in ("binary", "secant") else 0,
                   depth_units=depth_units, clamp_uv=bool(clamp_uv), shadow_steps=shadow_steps,
                   lod=lod if lod.startswith("footprint") else lod == "depth",
                   normal_scheme=normal_scheme, uv_map=uv_map, interpolation=interpolation,
                   spare_stages=spare_stages, **({"search": search} if search != "linear" else {}),
                   **({"stops": list(stops)} if stops else {}), **({REPEAT_ZONE_OPTION: True} if repeat_zone else {}),
                   **({"cone_skip": cone_skip.name} if cone_skip else {}),
                   **({"cone_skip_steps": cone_skip_steps} if cone_skip and cone_skip_steps != 1 else {}))

    def build_tracer(tree):
        build(tree, height, max_steps=max_steps, refinement=refinement, refine_steps=refine_steps,
              depth_units=depth_units, clamp_uv=clamp_uv, shadow_steps=shadow_steps, lod=lod,
              normal_scheme=normal_scheme, uv_map=uv_map, interpolation=interpolation,
              spare_stages=spare_stages, search=search, stops=stops, repeat_zone=repeat_zone,
              cone_skip=cone_skip, cone_skip_steps=cone_skip_steps)

    return TECHNIQUE.ensure(options, build_tracer, name)


# The Principled branches of the brick wall's early-out trees: 4 stops and the last stage. Closures
# do not bound them (Cycles sums a shader's closures, 12 a Principled BSDF, and caps the sum at 64
# only to size the storage of a shading point, which holds the closures of the one branch it runs:
# tests/test_pom_early_out.py renders 8 stops bit for bit); every branch costs compile time, and at
# the brick's defaults nearly every ray hits before the second stop (docs/brick.md).
EARLY_OUT_BRANCHES = 5


def early_out_stops(max_steps, branches=EARLY_OUT_BRANCHES):
    """``branches - 1`` stops spread evenly from a quarter of ``max_steps`` by eighths (32 steps:
    8, 12, 16, 20): the first placement, kept for the brick wall's tracers; the heightmap materials
    use the 4 stops of :func:`hit_stops`."""
    stops = sorted({round(max_steps * (2 + i) / 8) for i in range(branches - 1)} - {0})
    return tuple(k for k in stops if k < max_steps)


# Where the stops of :func:`hit_stops` lie, as fractions of Max Steps, by their count: the stops
# with the fewest stages paid on average (a ray pays every stage up to the first stop at or after
# its hit), found by dynamic programming over the stages at which rays of the bench's reliefs hit
# at 45° and 70° (Min Steps a quarter of Max Steps; counted in numpy, core.pom.Trace.searched).
# 8 stops (32 steps: 2, 5, 8, 10, 12, 14, 17, 21) pay fewest per pixel; 12 would save a quarter of
# a stage more. But each stop costs Cycles a refinement more to compile (3 secant steps: about 8 ms
# a stop at 12 stops, 13 ms at 24), and charged for it (0.7 of a stage each, a render of the
# bench's one sample) 4 stops pay fewest (32 steps: 3, 8, 12, 18).
HIT_STOP_FRACTIONS = {8: (2 / 32, 5 / 32, 8 / 32, 10 / 32, 12 / 32, 14 / 32, 17 / 32, 21 / 32),
                      4: (3 / 32, 8 / 32, 12 / 32, 18 / 32)}


def hit_stops(max_steps, count=8):
    """The stops of Cycles' early-out tree (:func:`early_out_shader`) for a tracer of
    ``max_steps`` stages: dense where rays hit, at ``HIT_STOP_FRACTIONS[count]`` of ``max_steps``
    (8 stops, 32 steps: 2, 5, 8, 10, 12, 14, 17, 21; 16: 1, 2, 4, 5, 6, 7, 8, 10. 4 stops, 32
    steps: 3, 8, 12, 18). The sidebar's Parallax and Roughened materials use 4: their shadows and
    normals make every branch larger, and with 8 they rebuild four times slower and render no faster
    (``bench cost``)."""
    if count not in HIT_STOP_FRACTIONS:
        raise ValueError(f"count={count!r}: allowed are {', '.join(map(str, sorted(HIT_STOP_FRACTIONS)))}")
    stops = {round(max_steps * fraction) for fraction in HIT_STOP_FRACTIONS[count]}
    return tuple(sorted(k for k in stops if 1 <= k < max_steps))


def early_out_shader(g, trace, stops, shade, last):
    """Cycles' shader of a tracer built with ``stops``: after each stage k a Mix Shader with
    factor "Go k" chooses between ``shade(k)`` (the shader of the hit after stage k) and the
    shader of the later stages, the last of them ``last`` (of the hit after every stage).

    Cycles' SVM compiles the nodes that feed only one input of a Mix Shader behind a jump taken
    when that input's weight is zero (scene/svm.cpp, SVMCompiler::generate_multi_closure), so a
    shading point runs the stages up to the first stop after its hit and one refinement and
    shading, and skips the rest; the result is the single chain's, bit for bit."""
    shader = last
    for k in reversed(stops):
        shader = g.out(g.node("ShaderNodeMixShader", {0: g.out(trace, f"Go {k}"), 1: shade(k), 2: shader}), "Shader")
    return shader


def use_repeat_zone(search="linear"):
    """Whether the sidebar's tracers run the linear search and the self-shadow samples in Repeat
    Zones: wherever Blender has them (5.0+). EEVEE compiles the zone as one loop, so its first render stays near its 32-step
    time at any step count (128 steps: a fifth of the unrolled stages' time on 5.3, a ninth on
    5.0); Cycles unrolls the zone into the unrolled stages' nodes, so its renders are the same
    (``bench repeat``, docs/tracing.md)."""
    from ..addon import compat

    return search == "linear" and compat.shader_repeat_zones()


def zone_shadows(g):
    """Build the self-shadow samples of the tracer graph ``g`` (and the groups it calls) as one
    Repeat Zone (Blender 5.0+): the sample step counts j as a zone item, so its fraction and weight
    are those of the unrolled samples, bit for bit."""
    g.zone_loops.add(SHADOW_SAMPLE_GROUP_NAME)


def check_repeat_zone(repeat_zone, search="linear"):
    """Refuse a Repeat Zone search where this Blender has none (before 5.0) or for the cone search."""
    from ..addon import compat

    if not repeat_zone:
        return False
    if repeat_zone is not True:
        raise ValueError(f"repeat_zone={repeat_zone!r}: allowed are True and False")
    if not compat.shader_repeat_zones():
        import bpy

        raise ValueError(f"repeat_zone=True: allowed from Blender 5.0 (this is {bpy.app.version_string.split()[0]}); "
                         "shader node trees before have no Repeat Zone")
    if search != "linear":
        raise ValueError(f"repeat_zone=True with search={search!r}: allowed only with search 'linear'")
    return True


def _check_search(search, spare_stages):
    core.check_search(search)
    if search == "cone" and spare_stages != "freeze":
        raise ValueError(f"spare_stages={spare_stages!r} with search='cone': allowed is 'freeze'")


def _check_cone_skip(cone_skip, search, spare_stages, steps):
    """``steps`` as the count of cone steps, once ``cone_skip`` and the search allow it."""
    steps = core.check_cone_skip_steps(steps)
    if cone_skip is None:
        return steps
    if type(cone_skip).__name__ != "Image":
        raise ValueError(f"cone_skip={getattr(cone_skip, 'name', cone_skip)!r}: allowed are None and an image "
                         "of the height's cone ratios in red (core.cone.cone_ratios)")
    if search != "linear" or spare_stages != "freeze":
        raise ValueError(f"cone_skip={cone_skip.name!r} with search={search!r}, spare_stages={spare_stages!r}: "
                         "allowed only with search 'linear' and spare_stages 'freeze'")
    return steps


def node(tree, group, *, uv_map="UVMap"):
    """A Group node of ``group`` in material ``tree`` with a UV Map node of ``uv_map`` on its UV
    (``""``: the active render UV map; pass the group's own ``uv_map``)."""
    uv = tree.nodes.new("ShaderNodeUVMap")
    uv.uv_map = uv_map
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    tree.links.new(uv.outputs["UV"], node.inputs["UV"])
    uv.location = (node.location.x - 200, node.location.y)
    return node


ensure_pom_group, pom_node = ensure, node  # the names the benches call


def demo_height_group(name=None, *, tiles=1):
    """The demo relief of ``core.pom.demo_height`` as a height source group (Vector "UV") → (Float "Height"),
    repeated ``tiles`` times per UV unit (default name "Bumpkit Demo Height", with "×tiles" when repeated)."""
    name = name or "Bumpkit Demo Height" + (f" ×{tiles:g}" if tiles != 1 else "")

    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
        g = Graph(tree)
        uv = g.input("UV")
        u, v, _ = g.separate(g.scale(uv, float(tiles)) if tiles != 1 else uv)
        x, y = g.fract(u), g.fract(v)
        dx, dy = x - 0.3, y - 0.6
        dome = g.math("SUBTRACT", 0.9, (dx * dx + dy * dy) * 6.0, clamp=True)
        block = g.greater(x, 0.55) * g.less(x, 0.85) * g.greater(y, 0.15) * g.less(y, 0.45) * 0.7
        ramp = g.abs(g.fract((x + y) * 2.0) * 2.0 - 1.0) * 0.15 + 0.15
        g.output("Height", g.max(g.max(dome, block), ramp))

    return ensure_group(name, {"demo": 1, **({"tiles": float(tiles)} if tiles != 1 else {})}, build)


DEMO_BAKE_KIND = "demo_height"  # the tag of the demo relief's bake
# texels of the bake: its height error stays below 0.004 (bench cost "demo bake" row)
DEMO_BAKE_TEXELS = 512


def demo_bake_image(size=DEMO_BAKE_TEXELS):
    """The demo relief baked by numpy (``core.pom.demo_bake``: the relief without its block in
    red, the block's signed distance in green) into a packed ``size``² float image, tagged; made
    once per size and version of the relief and shared by every material (found again by its
    signature)."""
    import bpy
    import numpy as np

    from .images import float_image
    from .tags import TAG, tag

    signature = json.dumps({"demo": 2, "size": size})
    for image in bpy.data.images:
        if image.get(TAG) == DEMO_BAKE_KIND and image.get("bumpkit_signature") == signature and image.library is None:
            return image
    bake = core.demo_bake(size)
    rgb = np.concatenate([bake, np.zeros_like(bake[..., :1])], -1)
    image = tag(float_image(f"Bumpkit Demo Height {size}", rgb), DEMO_BAKE_KIND)
    image["bumpkit_signature"] = signature
    return image


def baked_demo_height_group(tiles=1, size=DEMO_BAKE_TEXELS):
    """:func:`demo_height_group` read from :func:`demo_bake_image` as ``core.pom.demo_bake_sampler``
    reads it (bilinear within the repeat): one texture read instead of the relief's formula."""
    image = demo_bake_image(size)

    def build(tree):
        add_socket(tree, "UV", "INPUT", "NodeSocketVector")
        add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
        g = Graph(tree)
        uv = g.input("UV")
        repeat = g.vmath("FRACTION", g.scale(uv, float(tiles)) if tiles != 1 else uv)
        texel = g.image(image, repeat, extension="EXTEND")
        g.output("Height", g.max(texel.x, g.greater(texel.y, 0.0) * float(core.DEMO_BLOCK_HEIGHT)))

    name = f"Bumpkit Demo Height Baked {size}" + (f" ×{tiles:g}" if tiles != 1 else "")
    return ensure_group(name, {"baked_demo": 3, "image": image.name, "tiles": float(tiles)}, build)


def remove_unused_demo_bakes():
    """Remove the demo relief's bakes (and the groups left over from reading them) that no
    material uses any more."""
    import bpy

    from .tags import TAG

    remove_unused_images({i.name for i in bpy.data.images if i.get(TAG) == DEMO_BAKE_KIND and i.library is None})


def demo_height_function(tiles=1):
    """The OSL height function of the demo relief repeated ``tiles`` times per UV unit, for
    :func:`osl_source` (``"demo"`` itself when not repeated)."""
    if tiles == 1:
        return "demo"
    return f"float bumpkit_height_function(point uv) {{ return bumpkit_demo_height(uv * {float(tiles)!r}); }}"


def osl_source(height_function=None):
    """The text of ``osl/pom.osl`` with its headers; ``height_function`` (OSL code defining
    ``float bumpkit_height_function(point uv)``) compiles a procedural height in instead of the
    image lookup. ``"demo"`` compiles in the demo relief."""
    from .osl import osl_source as load

    source = load("pom")
    if height_function is None:
        return source
    if height_function == "demo":
        height_function = "float bumpkit_height_function(point uv) { return bumpkit_demo_height(uv); }"
    marker = "float pom_height("
    head, tail = source.split(marker, 1)
    return f"{head}#define BUMPKIT_HEIGHT_FUNCTION\n{height_function}\n\n{marker}{tail}"


def osl_script_node(tree, height_function=None, *, name="Bumpkit POM", image=None):
    """A compiled script node of ``osl/pom.osl`` in ``tree`` (see :func:`osl_source`), with the
    image orientation of this Blender version set; ``image`` (a Blender image of a file) sets
    HeightMap, the image size the script's lookup needs and the normals' TexelU/V to one texel
    (:func:`image_texel`)."""
    from ..addon import compat
    from .osl import ensure_oslquery_path, script_node

    ensure_oslquery_path()  # before the node exists: Cycles compiles on assignment too
    text = f"{name} ({height_function or 'image'})" if height_function in (None, "demo") else f"{name} (custom)"
    node = script_node(tree, osl_source(height_function), name=name, text_name=text)
    node.inputs["ImageFlipV"].default_value = int(compat.osl_texture_flip_v())
    if image is not None:
        import bpy

        cols, rows = image.size
        if not (image.filepath and cols > 0 and rows > 0):
            raise ValueError(f"image={image.name!r}: must be an image loaded from a file, with pixels")
        node.inputs["HeightMap"].default_value = bpy.path.abspath(image.filepath)
        node.inputs["ImageWidth"].default_value = cols
        node.inputs["ImageHeight"].default_value = rows
        node.inputs["TexelU"].default_value, node.inputs["TexelV"].default_value = image_texel(image)
    return node
