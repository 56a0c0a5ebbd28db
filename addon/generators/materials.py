# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar's material generators: each technique's node group wired into a material.

Every generator's options are stated here once (the sidebar's properties and the README's
tables are made from them); the techniques' own builders do the work.
"""

from dataclasses import replace

from ...node_groups import flakes, pom, sps
from ...node_groups.lights import drive_light_direction
from .. import compat
from ..core import dspatch as dspatch_core
from ..core import flakes as flake_core
from ..core import patchmap as patchmap_core
from ..core import patterns as pattern_core
from ..core import pom as pom_core
from ..core.params import Param
from . import Choice, Generator, ImageOption


def _principled(tree):
    """Clear ``tree`` and return (Principled BSDF, Material Output), linked."""
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (300.0, 0.0)
    shader = tree.nodes.new("ShaderNodeBsdfPrincipled")
    tree.links.new(shader.outputs["BSDF"], output.inputs["Surface"])
    return shader, output


# ------------------------------------------------------------------------------------------
# SubPixelSurface: brushed metal and micro-particle paint (thesis §4.5)

SPS_SAMPLES = Choice("Samples", (("3", "3", "one patch column (the thesis' SPS-EM)"),
                                 ("9", "9", "the whole 3 × 3 patch"),
                                 ("24", "24", "eight patches: smoother highlights, slower")), "9",
                     "normals combined per shading point")
SPS_DIRECTION = Choice("Brush", (("GLOBAL", "Straight", "one brush angle everywhere"),
                                 ("RADIAL", "Spun", "circles around a centre, like a pot lid"),
                                 ("LINEAR", "Twisting", "the angle turns along U"),
                                 ("INPUT", "Direction input", "along Direction, or along any vector wired to the "
                                                              "SPS group's Direction input (e.g. a texture)")),
                       "GLOBAL", "how the brush direction varies over the surface")
SPS_SHADING = Choice("Shading", (
    ("PBR", "Physically based", "a Diffuse and a GGX Glossy BSDF per normal (Cycles and EEVEE)"),
    ("CLASSIC", "Classic SPS", "the thesis' ambient + Lambert + Phong per normal towards the Light, as Emission"),
    ("SPS_EM", "SPS-EM", "Classic SPS plus the Environment Image looked up with the averaged normal (Listing 10)"),
    ("SPS_EM_PER_NORMAL", "SPS-EM per normal", "Classic SPS plus one Environment Image lookup per normal")),
    "PBR", "how the normals are lit")
SHADING_OPTIONS = {"PBR": {"mode": "pbr"}, "CLASSIC": {"mode": "classic"},
                   "SPS_EM": {"mode": "classic", "environment": "average"},
                   "SPS_EM_PER_NORMAL": {"mode": "classic", "environment": "per_normal"}}
SPS_COMBINE = Choice("Combine", (("scaled", "Scaled", "the mean over the normals (the thesis' choice)"),
                                 ("saturated", "Saturated", "the sum, clipped at 1"),
                                 ("max", "Max", "the brightest normal")), "scaled",
                     "classic shading: how the normals' light adds up (§4.5.4)")
SPS_STEERING = Choice("Steering", (("none", "None", "SPS everywhere"),
                                   ("sine", "Sine band", "SPS only inside a sine band moving along U with the frame "
                                                         "(Listing 11)"),
                                   ("input", "Mask input", "SPS weighted by Mask, or by any value wired to the SPS "
                                                           "group's Mask input")), "none",
                      "where the brushed normals apply (steered SPS)")
ENVIRONMENT_IMAGE = ImageOption("Environment Image", "SPS-EM: the environment (equirectangular) the normals reflect")
SPS_VECTORS = {"Direction": sps.DEFAULT_DIRECTION, "Centre": sps.DEFAULT_CENTRE}
SPS_VALUES = ("Angle", "Twist", "Centre", "Direction", "Repeat", "Stretch", "Strength", "Anisotropy", "Mask",
              "Sine Frequency", "Sine Amplitude", "Sine Width", "Sine Speed", "Roughness", "Metallic", "Color",
              "Ambient", "Phong Intensity", "Shininess", "Environment Factor")


def _sps_options(names):
    """The SPS group's parameters as sidebar options (vectors with their (u, v) defaults)."""
    return tuple(replace(sps.PARAMS[name], default=SPS_VECTORS[name]) if name in SPS_VECTORS else sps.PARAMS[name]
                 for name in names)


def _sps_settings(values, preset):
    """The SPS group options (``node_groups/sps`` DEFAULTS keys) of the sidebar values."""
    options = {"samples": int(values.get("Samples", "9")), "direction": values.get("Brush", "GLOBAL"),
               "mask": values.get("Steering", "none"), "combine": values.get("Combine", "scaled"),
               **SHADING_OPTIONS[values.get("Shading", "PBR")]}
    if preset == "particles":
        options["direction"] = "RANDOM"
    if options.get("environment", "none") != "none" and values.get("Environment Image") is not None:
        options["environment_image"] = values["Environment Image"].name
    return options


def _sps_shown(values):
    """The brushed-metal options the current values use (the sidebar shows only these)."""
    options = sps.check_options(_sps_settings(values, "brushed"), environment="none")
    shown = {SPS_SAMPLES.name, SPS_DIRECTION.name, SPS_SHADING.name, SPS_STEERING.name, *sps.used_params(options)}
    if values.get("Shading", "PBR") != "PBR":
        shown.add(SPS_COMBINE.name)
    if values.get("Shading", "PBR").startswith("SPS_EM"):
        shown |= {ENVIRONMENT_IMAGE.name, "Environment Factor"}
    return shown


def _validate_sps(values, backend):
    if values.get("Shading", "PBR").startswith("SPS_EM") and values.get("Environment Image") is None:
        raise ValueError(f"Environment Image=None: Shading={values['Shading']!r} needs an environment image; "
                         "allowed are an image, or Shading 'PBR' or 'CLASSIC'")


def _build_sps(preset):
    def build(material, values, backend, light):
        options = _sps_settings(values, preset)
        used = set(sps.used_params(sps.check_options({**sps.PRESETS[preset], **options})))
        inputs = {name: values[name] for name in SPS_VALUES if name in values and name in used}
        for name in ("Color", *SPS_VECTORS):
            if name in inputs:
                inputs[name] = (*inputs[name][:3], 1.0)[:4 if name == "Color" else 3]
        node = sps.build_material(material, options, preset=preset, values=inputs)
        if options["mode"] == "classic":
            sps.drive_light_direction(node, light)

    return build


BRUSHED_METAL = Generator(
    key="brushed_metal", label="Brushed metal", icon="MATERIAL",
    description="SubPixelSurface anisotropic metal: per-pixel micro-patches brushed along a direction",
    options=(SPS_SAMPLES, SPS_DIRECTION, SPS_SHADING, SPS_COMBINE, SPS_STEERING, ENVIRONMENT_IMAGE,
             *_sps_options(SPS_VALUES)),
    build=_build_sps("brushed"), validate=_validate_sps, shown=_sps_shown, uses_light=True)

PAINT_METHOD = Choice("Paint", (("FLAKES", "Metallic flakes", "glints: one GGX-tilted mirror flake per "
                                                                "jittered cell, under a clear coat"),
                                 ("SPS", "SubPixelSurface", "the thesis' SPS with a random direction per cell")),
                      "FLAKES", "how the paint's sparkle is made")
SPS_PAINT_OPTIONS = (SPS_SAMPLES, *_sps_options(("Repeat", "Strength", "Roughness", "Metallic", "Color")))
FLAKE_PAINT_OPTIONS = (*flake_core.PARAMS, *flake_core.PAINT)


def _build_micro_paint(material, values, backend, light):
    if values.get("Paint", "FLAKES") == "SPS":  # the SPS group works under OSL too: no script of its own
        _build_sps("particles")(material, values, backend, light)
    else:
        flakes.build_material(material, values, backend)


def _micro_paint_shown(values):
    chosen = SPS_PAINT_OPTIONS if values.get("Paint", "FLAKES") == "SPS" else FLAKE_PAINT_OPTIONS
    return {PAINT_METHOD.name, *(option.name for option in chosen)}


MICRO_PAINT = Generator(
    key="micro_paint", label="Micro-particle paint", icon="MATERIAL",
    description="Car paint: metallic flakes that glint under a clear coat (or the thesis' SubPixelSurface)",
    options=(PAINT_METHOD, *FLAKE_PAINT_OPTIONS, *SPS_PAINT_OPTIONS),
    build=_build_micro_paint, shown=_micro_paint_shown, backends=("nodes", "osl"))


# ------------------------------------------------------------------------------------------
# BumpPatterns (thesis §4.6)

def _preset_choice(kind, default):
    names = [name for name in pattern_core.presets() if pattern_core.load(name)["kind"] == kind]
    items = tuple((name, name.replace("_", " ").capitalize(), pattern_core.load(name).get("description", ""))
                  for name in names)
    return Choice("Pattern", items, default, "a preset of addon/presets/patterns (chain mail and rounded tiles "
                                             "need the OSL backend)" if kind == "raytraced" else
                  "a preset of addon/presets/patterns")


def _build_pattern(material, values, backend, light):
    from ...node_groups import patterns
    from .. import patterns_osl

    pattern = pattern_core.load(values["Pattern"])
    if PATTERN_TILING.name in values:  # raytraced patterns: cells per UV unit, times the preset's
        pattern = {**pattern, "tiles": [tiles * values[PATTERN_TILING.name] for tiles in pattern["tiles"]]}
    shadows = bool(values.get("Shadows", False))
    name = f"BumpPattern {pattern['name']} ({material.name})"  # per material: each keeps its own options
    tree = material.node_tree
    shader, _ = _principled(tree)
    if backend == "osl":
        node = patterns_osl.script_node(tree, pattern, shadows=shadows, name=name)
        sign = tree.nodes.new("ShaderNodeGroup")  # the UV map's tangent sign (mirrored islands)
        sign.node_tree = patterns.ensure_sign_group("")
        tree.links.new(sign.outputs["Sign"], node.inputs["TangentSign"])
    else:
        node = tree.nodes.new("ShaderNodeGroup")
        node.node_tree = patterns.ensure(pattern, shadows=shadows, name=name, uv_map="")
    node.location = (-300.0, 0.0)
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    tangent = tree.nodes.new("ShaderNodeTangent")
    tangent.direction_type = "UV_MAP"
    tangent.uv_map = ""  # the object's active UV map, whatever its name
    tree.links.new(coordinates.outputs["UV"], node.inputs["UV"])
    tree.links.new(tangent.outputs["Tangent"], node.inputs["Tangent"])
    for name, target in (("Color", "Base Color"), ("Roughness", "Roughness"), ("Metallic", "Metallic"),
                         ("Normal", "Normal"), ("Alpha", "Alpha")):
        tree.links.new(node.outputs[name], shader.inputs[target])
    if shadows:
        shadow = tree.nodes.new("ShaderNodeMix")
        shadow.data_type = "RGBA"
        shadow.blend_type = "MULTIPLY"
        shadow.inputs["Factor"].default_value = 1.0
        tree.links.new(node.outputs["Color"], shadow.inputs[6])
        tree.links.new(node.outputs["Shadow"], shadow.inputs[7])
        tree.links.new(shadow.outputs[2], shader.inputs["Base Color"])
        drive_light_direction(node.inputs["Light"], light)


def _validate_pattern(values, backend):
    from ...node_groups import patterns

    if backend == "nodes":
        patterns.check_nodes_support(pattern_core.load(values["Pattern"]))


SHADOWS = Param("Shadows", False, 0, 1, description="darken where the relief itself hides the light (pick a Light)",
                socket_type="NodeSocketBool")
SHADOW_SAMPLES = 16  # the self-shadow samples of Shadows on
# The presets at the scale of the objects of a new file (the node groups and the benches keep
# the preset's cells): a 2 m cube face spans 0.25 UV, so the rivets' 4 cells per UV unit, times
# 4, put 4 × 4 rivets of about 30 cm on each face (a cell of 39 × 20 cm on a UV sphere of radius 1 m).
PATTERN_TILING = Param("Tiling", 4.0, 0.25, 100.0, unit="× the preset's cells",
                       description="how many times denser than the preset the cells repeat over the UV map")

PATTERN_2D = Generator(
    key="pattern_2d", label="2D pattern", icon="TEXTURE",
    description="Ornaments from implicit shapes with analytic normals, sharp at any size (hole grid, sine stripe)",
    options=(_preset_choice("2d", "perforated_sheet"),), build=_build_pattern, validate=_validate_pattern,
    backends=("nodes", "osl"))

RAYTRACED_PATTERN = Generator(
    key="raytraced_pattern", label="Raytraced pattern", icon="TEXTURE",
    description="Bodies (spheres, cylinders, cones, boxes, tori) ray-traced per pixel below the surface",
    options=(_preset_choice("raytraced", "rivets"), PATTERN_TILING, SHADOWS), build=_build_pattern,
    validate=_validate_pattern,
    backends=("nodes", "osl"),
    uses_light=True)


# ------------------------------------------------------------------------------------------
# Heightmap tracing: parallax occlusion and relief mapping (thesis §3.4)

# The sidebar caps the unrolled stages lower than the tracer allows: each stage is built per material.
POM_STEPS = replace(pom_core.STEPS, max=128, description="linear steps at grazing views")
POM_REFINEMENT = Choice("Refinement", (("none", "None", "linear search only"),
                                       ("pom", "POM", "interpolate the last two samples"),
                                       ("binary", "Relief (binary)", "4 halvings: relief mapping"),
                                       ("secant", "Secant", "4 regula-falsi steps")), "pom",
                        "how the hit between the last two samples is found")
POM_NORMALS = Choice("Normals", (("4", "4 neighbours", "the thesis' Listing 6"),
                                 ("central", "Central differences", "as accurate as 4, cheaper"),
                                 ("sobel", "Sobel", "smoother on noisy heights")), "4",
                     "normals of the height field at the traced point")
POM_SEARCH = Choice("Search", (("linear", "Linear", "steps of one size down the height"),
                               ("cone", "Cone", "cone step mapping: each step as long as a cone map baked "
                                                "from the height image allows (Nodes backend)")), "linear",
                    "how the tracer looks for the surface before refining the hit")
HEIGHT_IMAGE = ImageOption("Height Image", "heights, 1 = top (white), 0 = deepest; none: a demo relief")
COLOR_IMAGE = ImageOption("Color Image", "base colour read at the traced UV; none: grey shaded by height")
PARALLAX_DEPTH = pom_core.UV_DEPTH
SILHOUETTE = Param("Silhouette", False, 0, 1, description="transparent where the traced ray leaves the 0..1 tile",
                   socket_type="NodeSocketBool")
# The demo relief at the scale of the objects of a new file (the node group and the benches keep
# one relief per UV unit): a 2 m cube face spans 0.25 UV, so 8 repeats put 2 × 2 reliefs of 1 m
# on each face (0.8 × 0.4 m on a UV sphere of radius 1 m); Depth is measured per repeat, so the
# relief keeps its proportions at any count.
DEMO_TILES = Param("Demo Tiles", 8, 1, 64, unit="per UV unit", socket_type="NodeSocketInt",
                   description="repeats of the demo relief along U and V, Depth measured per repeat "
                               "(without a Height Image)")
DEMO_HEIGHT = Choice("Demo Height", (
    ("BAKED", "Baked", f"the relief baked into a {pom.DEMO_BAKE_TEXELS}² float image, once: one texture read "
                       "per step (Nodes backend)"),
    ("PROCEDURAL", "Procedural", "the relief's formula at every step: exact, slower (what the OSL backend "
                                 "compiles in)")), "BAKED", "what each tracing step of the demo relief reads")


def _traced_material(material, height, values, light, *, texel_image=None, texel=None):
    """``material``: ``height`` (an image or a height group) traced by POM into a Principled BSDF.

    ``values`` holds the tracing options (Depth, Max Steps, Refinement, Normals, Shadows,
    Silhouette) and optionally a Color Image read at the traced UV. The normals' neighbours lie
    one texel of ``texel_image`` apart (default: ``height`` when it is an image), or ``texel``
    (U, V) apart (a procedural height without it keeps the group's default).
    """
    shadows = bool(values["Shadows"])
    clamp_uv = bool(values.get("Silhouette", False))
    search, source = values.get("Search", "linear"), height
    early_out = compat.cycles_early_out("heightmap", int(values["Max Steps"]), SHADOW_SAMPLES if shadows else 0)
    stops = pom.hit_stops(int(values["Max Steps"]), 4) if early_out else ()
    if search == "cone":  # a height image's cone map, baked here and cached (pom.cone_map_image)
        source = pom.cone_map_image(height, wrap=not clamp_uv, owner=material.name)
    group = pom.ensure(
        source, name=f"Bumpkit POM ({material.name})", max_steps=int(values["Max Steps"]),
        refinement=values["Refinement"], refine_steps=4, clamp_uv=clamp_uv,
        shadow_steps=SHADOW_SAMPLES if shadows else 0, normal_scheme=values["Normals"], interpolation="Linear",
        uv_map="", search=search, stops=stops,  # "": the object's active UV map, whatever its name
        repeat_zone=pom.use_repeat_zone(search))
    pom.remove_stale_cone_maps(material.name, keep=source)
    tree = material.node_tree
    shader, _ = _principled(tree)
    node = pom.node(tree, group, uv_map="")
    node.location = (-500.0, 0.0)
    node.inputs["Depth"].default_value = values["Depth"]
    if texel_image is None and type(height).__name__ == "Image":
        texel_image = height
    if texel_image is not None:
        texel = pom.image_texel(texel_image)
    if texel is not None:
        node.inputs["Texel U"].default_value, node.inputs["Texel V"].default_value = texel
    _shade_traced(tree, shader, node, values, light, traced_uv="UV", light_direction="Light Direction")
    if stops:
        _early_out(tree, shader, node, stops, values)
    return node


def _early_out(tree, shader, node, stops, values):
    """Cycles' own Material Output: the tracer's early-out branches (``pom.early_out_shader``),
    one Principled BSDF each; EEVEE's keeps the one chain of every stage."""
    from ...node_groups.graph import Graph, S

    def shade(k):
        branch = tree.nodes.new("ShaderNodeBsdfPrincipled")
        _shade_traced(tree, branch, node, values, None, traced_uv=f"UV {k}", light_direction=None, suffix=f" {k}")
        return S(g, branch.outputs["BSDF"])

    g = Graph(tree)
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    output.target = "EEVEE"
    cycles = tree.nodes.new("ShaderNodeOutputMaterial")
    cycles.target = "CYCLES"
    cycles.location = (300.0, -300.0)
    last = S(g, shader.outputs["BSDF"])
    tree.links.new(pom.early_out_shader(g, node, stops, shade, last).socket, cycles.inputs["Surface"])


def _traced_material_osl(material, image, values, light, *, demo_tiles=1, texel=None):
    """``_traced_material`` with the tracer as ``osl/pom.osl`` (Cycles on the CPU with OSL):
    the same options, the image read from its file (none: the demo relief compiled in, repeated
    ``demo_tiles`` times per UV unit, its normals' neighbours ``texel`` (U, V) apart)."""
    from ..core.pom import REFINEMENTS

    tree = material.node_tree
    shader, _ = _principled(tree)
    node = pom.osl_script_node(tree, None if image is not None else pom.demo_height_function(demo_tiles),
                               image=image, name=f"Bumpkit POM ({material.name})")
    if texel is not None:
        node.inputs["TexelU"].default_value, node.inputs["TexelV"].default_value = texel
    node.location = (-500.0, 0.0)
    uv = tree.nodes.new("ShaderNodeUVMap")
    uv.uv_map = ""  # the object's active UV map, whatever its name
    uv.location = (-700.0, 0.0)
    tree.links.new(uv.outputs["UV"], node.inputs["UV"])
    settings = {"Depth": values["Depth"], "MaxSteps": int(values["Max Steps"]),
                "Refinement": REFINEMENTS.index(values["Refinement"]), "RefineSteps": 4,
                "ClampUV": int(bool(values.get("Silhouette", False))),
                "ShadowSteps": SHADOW_SAMPLES if values["Shadows"] else 0,
                "NormalScheme": values["Normals"], "Interpolation": "linear"}
    for name, value in settings.items():
        node.inputs[name].default_value = value
    _shade_traced(tree, shader, node, values, light, traced_uv="TracedUV", light_direction="LightDirection")
    return node


def _shade_traced(tree, shader, node, values, light, *, traced_uv, light_direction, suffix=""):
    """Wire a tracer ``node`` (group or OSL script; its UV output and light input named as given)
    into ``shader``: base colour from the Color Image at the traced UV, or grey shaded by the
    height; times the self-shadow towards ``light`` when Shadows is on; normal and alpha.
    ``suffix``: read the outputs after one stage (" k", ``pom.build``'s stops); ``light_direction``
    None: the light is already driven."""
    if values.get("Color Image") is not None:
        color = tree.nodes.new("ShaderNodeTexImage")
        color.image = values["Color Image"]
        tree.links.new(node.outputs[traced_uv], color.inputs["Vector"])
        base = color.outputs["Color"]
    else:
        ramp = tree.nodes.new("ShaderNodeValToRGB")
        low, high = ramp.color_ramp.elements
        low.color, high.color = (0.18, 0.17, 0.16, 1.0), (0.75, 0.72, 0.68, 1.0)
        tree.links.new(node.outputs[f"Height{suffix}"], ramp.inputs["Fac"])
        base = ramp.outputs["Color"]
    if values["Shadows"]:
        darken = tree.nodes.new("ShaderNodeMix")
        darken.data_type = "RGBA"
        darken.blend_type = "MULTIPLY"
        darken.inputs["Factor"].default_value = 1.0
        tree.links.new(base, darken.inputs[6])
        tree.links.new(node.outputs[f"Shadow{suffix}"], darken.inputs[7])
        base = darken.outputs[2]
        if light_direction is not None:
            drive_light_direction(node.inputs[light_direction], light)
    tree.links.new(base, shader.inputs["Base Color"])
    tree.links.new(node.outputs[f"Normal{suffix}"], shader.inputs["Normal"])
    tree.links.new(node.outputs[f"Alpha{suffix}"], shader.inputs["Alpha"])


def _demo_tracing(values):
    """(demo tiles, the values with Depth per UV unit, the normals' texel (U, V)) of the demo
    relief repeated ``Demo Tiles`` times: Depth and texel shrink with the relief."""
    tiles = int(values.get(DEMO_TILES.name, 1))
    texel = (pom_core.TEXEL_U.default / tiles, pom_core.TEXEL_V.default / tiles)
    return tiles, {**values, "Depth": values["Depth"] / tiles}, texel


def _build_parallax(material, values, backend, light):
    image = values["Height Image"]
    if image is not None and backend == "osl":
        _traced_material_osl(material, image, values, light)
    elif image is not None:
        _traced_material(material, image, values, light)
    else:
        tiles, demo_values, texel = _demo_tracing(values)
        if backend == "osl":
            _traced_material_osl(material, None, demo_values, light, demo_tiles=tiles, texel=texel)
        else:
            baked = values.get(DEMO_HEIGHT.name, DEMO_HEIGHT.default) == "BAKED"
            height = pom.baked_demo_height_group(tiles) if baked else pom.demo_height_group(tiles=tiles)
            _traced_material(material, height, demo_values, light, texel=texel)
    pom.remove_unused_demo_bakes()  # a bake this material read before, if no other material reads it


def _validate_parallax(values, backend):
    image = values["Height Image"]
    if values["Search"] == "cone" and (backend == "osl" or image is None):
        raise ValueError(f"Search='cone' with {'the OSL backend' if image is not None else 'no Height Image'}: "
                         "allowed is a Height Image on the Nodes backend (its cone map is baked into the file)")
    if backend == "osl" and image is not None and (not image.filepath or image.packed_file is not None):
        raise ValueError(f"Height Image={image.name!r}: the OSL backend reads the image from its file; "
                         "allowed is an image loaded from a file (not packed or generated), or the Nodes backend")


def _parallax_shown(values):
    """The Parallax options the values use: the demo relief's own only without a Height Image."""
    demo_only = {DEMO_TILES.name, DEMO_HEIGHT.name} if values.get(HEIGHT_IMAGE.name) is not None else set()
    return {option.name for option in PARALLAX.options} - demo_only


PARALLAX = Generator(
    key="parallax", label="Parallax from image", icon="IMAGE_DATA",
    description="Parallax occlusion / relief mapping of a height image, with self-shadowing and silhouettes",
    options=(HEIGHT_IMAGE, COLOR_IMAGE, DEMO_TILES, DEMO_HEIGHT, PARALLAX_DEPTH, POM_STEPS, POM_SEARCH, POM_REFINEMENT,
             POM_NORMALS, SHADOWS, SILHOUETTE),
    build=_build_parallax, validate=_validate_parallax, shown=_parallax_shown, backends=("nodes", "osl"),
    uses_light=True)


# ------------------------------------------------------------------------------------------
# DSPatchmaps roughening a heightmap, or building one (thesis §4.4.3)

PATCH_SIZE = Choice("Patch Size", (("9", "9 × 9", "coarse detail"), ("17", "17 × 17", "medium detail"),
                                   ("33", "33 × 33", "fine detail")), "17", "texels per DiamondSquare patch")
# The bake's and the variation's declarations, narrowed to what a sidebar property holds and a
# slider shows: an int property has 32 bits, roughness above 1 makes the finest level the largest.
PATCH_SEED = replace(patchmap_core.SEED, max=2**31 - 1, description="seed of the DiamondSquare bake")
PATCH_ROUGHNESS = replace(patchmap_core.ROUGHNESS, max=1.0,
                          description="how fast the DiamondSquare amplitude falls from level to level")
PATCH_CELLS = replace(dspatch_core.CELLS_X, name="Cells", default=8.0, description="patch cells along U and V")
PATCH_INTENSITY = replace(dspatch_core.INTENSITY, default=0.1,
                          description="height of the patches' detail (on an image) or of the whole heightmap "
                                      "(without)")


def _cached_image(name, signature, make):
    """The packed float image ``name`` made by ``make()`` ((H, W) heights), made again only when
    ``signature`` changes (so editing other settings never re-bakes)."""
    import bpy

    from ...node_groups.images import float_image
    from ...node_groups.tags import tag

    image = bpy.data.images.get(name)
    if image is None or image.get("bumpkit_signature") != signature:
        pixels = make()
        if image is not None:
            bpy.data.images.remove(image)
        image = tag(float_image(name, pixels), "patchmap")
        image["bumpkit_signature"] = signature
    return image


def _patch_image(material, values):
    """The material's DSPatchmap (4 × 4 patches) as a packed float image, and its layout."""
    layout = patchmap_core.make_layout(size=int(values["Patch Size"]), count=(4, 4), seed=int(values["Seed"]),
                                  roughness=float(values["Roughness"]))
    signature = repr((layout.size, layout.columns, layout.rows, layout.seed, layout.amplitudes))
    return _cached_image(f"Bumpkit DSPatchmap ({material.name})", signature, lambda: patchmap_core.bake(layout)), layout


PATCH_HEIGHTMAP_TEXELS = 512  # the baked heightmap made of patches: 512² texels per tile


def _build_roughened(material, values, backend, light):
    from ...node_groups import dspatch_variation as variation
    from ..core import brick as brick_core

    image, layout = _patch_image(material, values)
    cells = float(values["Cells"])
    if values["Height Image"] is not None:
        height = variation.image_variation_height(
            values["Height Image"], image, layout, repeat=(cells, cells), intensity=values["Intensity"],
            name=f"Bumpkit Roughened Height ({material.name})")
    else:
        # A heightmap made only of patches is static, so it is baked (numpy, the reference of
        # dspatch_variation.patch_heightmap_group) and traced as an image: far cheaper per pixel
        # than the procedural group, which with tracing and normals overflows 4.2's SVM stack.
        def bake():
            u, v = brick_core.pixel_centre_uv(PATCH_HEIGHTMAP_TEXELS, PATCH_HEIGHTMAP_TEXELS)
            return brick_core.patch_heightmap(u, v, patchmap_core.bake(layout), layout.columns, layout.rows, layout.size,
                                              cells=(cells, cells), amplitude=float(values["Intensity"]))

        signature = repr((image["bumpkit_signature"], cells, float(values["Intensity"])))
        height = _cached_image(f"Bumpkit Patch Heightmap ({material.name})", signature, bake)
    _traced_material(material, height, values, light, texel_image=values["Height Image"])


ROUGHENED = Generator(
    key="roughened", label="Roughened heightmap (DSPatch)", icon="MOD_NOISE",
    description="DiamondSquare patches roughen a height image, or make a seamless heightmap of their own; traced",
    options=(ImageOption("Height Image", "the heightmap to roughen; none: a heightmap made only of patches"),
             PATCH_SIZE, PATCH_SEED, PATCH_ROUGHNESS, PATCH_CELLS, PATCH_INTENSITY, PARALLAX_DEPTH, POM_STEPS,
             POM_REFINEMENT, POM_NORMALS, SHADOWS),
    build=_build_roughened, uses_light=True)


GENERATORS = (PARALLAX, ROUGHENED, BRUSHED_METAL, MICRO_PAINT, PATTERN_2D, RAYTRACED_PATTERN)
