# SPDX-License-Identifier: GPL-3.0-or-later
"""Every switch between Blender versions, in one place (4.2 LTS through 5.3)."""

import bpy


def eevee_engine_id():
    """EEVEE's render-engine id: ``BLENDER_EEVEE_NEXT`` in 4.2-4.4, ``BLENDER_EEVEE`` from 5.0."""
    engines = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"


def engine_id(engine):
    """Map ``'CYCLES'`` or ``'EEVEE'`` (any case) to the render-engine id of this Blender."""
    name = engine.upper()
    if name == "CYCLES":
        return "CYCLES"
    if name in ("EEVEE", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"):
        return eevee_engine_id()
    raise ValueError(f"engine={engine!r}: allowed are 'CYCLES' and 'EEVEE'")


def new_material(name):
    """A material with a node tree. 5.0 creates the tree itself and deprecates ``use_nodes``."""
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    return material


def set_multilayer_exr(image_settings):
    """Multilayer EXR output; 5.0 added ``media_type``, which must be set first."""
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = "MULTI_LAYER_IMAGE"
    image_settings.file_format = "OPEN_EXR_MULTILAYER"


def set_single_image(image_settings, file_format):
    """Single-layer image output (PNG, EXR) in every supported version."""
    if hasattr(image_settings, "media_type"):
        image_settings.media_type = "IMAGE"
    image_settings.file_format = file_format


def osl_texture_flip_v():
    """Whether OSL ``texture(file, s, t)`` counts t from the top of the image (so t = 1 − v).

    Measured: 4.2 does (OpenImageIO's convention), 5.3 does not (t = v, Blender's). The switch
    at 5.0 is an assumption for the versions in between.
    """
    return bpy.app.version < (5, 0, 0)


# The tracers whose early-out trees were measured apart: the heightmap tracer (node_groups/pom.py)
# reading an image or a small height group, the same tracer reading the procedural brick (the
# brick wall's step tracer), the exact brick tracer (node_groups/brick_trace.py).
EARLY_OUT_TRACERS = ("heightmap", "brick steps", "exact brick")
# the most self-shadow samples of a heightmap tracer's early-out tree before 5.2 (Shadows: 16)
EARLY_OUT_SHADOW_STEPS_BEFORE_5_2 = 16


def _check_tracer(tracer):
    if tracer not in EARLY_OUT_TRACERS:
        raise ValueError(f"tracer={tracer!r}: allowed are {', '.join(map(repr, EARLY_OUT_TRACERS))}")


def cycles_early_out(tracer, steps, shadow_steps):
    """Whether a material gets Cycles' early-out tree of Mix Shaders (one Principled BSDF per stop
    of a tracer) beside EEVEE's one chain: for ``tracer`` (one of ``EARLY_OUT_TRACERS``) with
    ``steps`` stages and ``shadow_steps`` self-shadow samples (0: none).

    Cycles' SVM has 255 stack slots per shader and compiles a shader that needs more as an empty
    one (black, "out of SVM stack space"). Measured on every bpy from 4.2 to 5.3 (the figures:
    docs/tracing.md, "Early-out branches in Cycles"): from 5.2 every tree fits (the exact
    brick's within the cell steps :func:`cycles_stack_shadow_steps` allows). Before, with the
    groups' components read as dot products (:func:`separate_xyz_holds_unread_outputs`), a
    tracer's tree needs the same slots at any stage count; the heightmap tracer's fits with
    self-shadow (up to ``EARLY_OUT_SHADOW_STEPS_BEFORE_5_2`` samples), the brick tracers' only
    without (a shadow per stop of the procedural brick fills the stack at some brick options).
    The rest get the one chain: slower, the same image.
    """
    _check_tracer(tracer)
    if bpy.app.version >= (5, 2, 0):
        return True
    if tracer == "heightmap":
        return shadow_steps <= EARLY_OUT_SHADOW_STEPS_BEFORE_5_2
    return shadow_steps == 0


# Cycles' SVM stack for the brick wall's tracers: a rule per Blender, fitted below the largest cases
# that compile (docs/tracing.md, "Cycles' shader stack for the brick wall", has the figures). The
# exact brick tracer counts as base + a cell step × cells (+ self-shadow + a sample × samples)
# (+ Camera Rays Only), at most SVM_STACK_SLOTS; the step tracer and the baked height take at most
# so many samples at any step count (None: any). Measured on 4.2 to 4.5 (the same peaks: 33 cells
# 245, 34 over; 24 samples at 5 cells 253; step tracer 27 samples 251; baked 54 samples 252); on 5.0
# and 5.1 (no peaks logged: the same cases fit, but the baked height only up to 44 samples, 45 over,
# and the exact tracer at 33 cells with 1 sample overflows); on 5.2 and 5.3 (the groups keep Separate
# XYZ: every sample count fits, the exact tracer up to 37 cells without self-shadow, 36 with it, one
# fewer with Camera Rays Only). In hand: 3 or more samples; a cell step from 5.2, 10 slots before.
SVM_STACK_SLOTS = 255
CYCLES_STACK_RULES = {  # from (major, minor) on: exact brick (base, a cell step, self-shadow, a sample,
    # camera rays only) in slots; the most samples of the step tracer and of the baked height
    (4, 2): {"exact brick": (52, 6, 4, 8, 12), "brick steps": 24, "heightmap": 48},
    (5, 0): {"exact brick": (52, 6, 4, 8, 12), "brick steps": 24, "heightmap": 40},
    (5, 2): {"exact brick": (39, 6, 6, 0, 6), "brick steps": None, "heightmap": None},
}
CYCLES_STACK_REASON = ("Cycles before Blender 5.2 has too little shader stack" if bpy.app.version < (5, 2, 0)
                       else "Cycles has too little shader stack")


def cycles_stack_shadow_steps(tracer, steps, shadow_steps, camera_rays_only=False):
    """The most self-shadow samples, up to ``shadow_steps``, with which the brick wall's
    ``tracer`` ("exact brick" with ``steps`` cell steps, "brick steps", or "heightmap": the
    baked height) fits Cycles' SVM stack of this Blender; None when it does not fit even without
    self-shadow. A shader over the stack compiles empty and renders black ("out of SVM stack
    space").
    """
    _check_tracer(tracer)
    rule = CYCLES_STACK_RULES[max(v for v in CYCLES_STACK_RULES if v <= bpy.app.version[:2])]
    if tracer != "exact brick":
        return shadow_steps if rule[tracer] is None else min(shadow_steps, rule[tracer])
    base, per_cell, shadow, per_sample, camera_only = rule[tracer]
    room = SVM_STACK_SLOTS - base - per_cell * steps - (camera_only if camera_rays_only else 0)
    if room < 0:
        return None
    if room < shadow:
        return 0
    return shadow_steps if per_sample == 0 else min(shadow_steps, (room - shadow) // per_sample)


def separate_xyz_holds_unread_outputs():
    """Whether Cycles' SVM gives every output of a Separate XYZ node a stack slot and keeps the
    slot of an output that no node reads until the shader ends (a slot per unrolled stage that
    reads one component). Measured: through 5.1 a loop of 128 stages that each read the x of a
    Vector Math result runs out of the 255 slots (4.2: 45 slots at 16 stages, 141 at 64); with
    a dot product by (1, 0, 0) instead it needs 13 at any length; from 5.2 either fits."""
    return bpy.app.version < (5, 2, 0)


def shader_repeat_zones():
    """Whether shader node trees take a Repeat Zone (``GeometryNodeRepeatInput``/``Output``):
    from 5.0 (checked on 5.0.1, 5.1, 5.2 and 5.3.0; 4.4 and 4.5 refuse the node, "Not a geometry
    node tree"). Cycles unrolls a zone when it compiles the shader, EEVEE compiles a loop."""
    return bpy.app.version >= (5, 0, 0)


def vector_math_sign():
    """Whether the Vector Math node has the Sign operation (4.5 has it, 4.4 not)."""
    return "SIGN" in bpy.types.ShaderNodeVectorMath.bl_rna.properties["operation"].enum_items


def blend_relative_path_options():
    """Options of a FILE_PATH operator property that accepts "//" paths: newer versions
    (5.3 checked) warn without ``PATH_SUPPORTS_BLEND_RELATIVE``, which 4.2 does not know."""
    if "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties:
        return {"PATH_SUPPORTS_BLEND_RELATIVE"}
    return set()


def exit_bpy_module(status=0):
    """End a process that runs the pip ``bpy`` module, with exit ``status``.

    The 4.2 module crashes (SIGSEGV) while Python shuts down once an add-on has registered any
    Python callback (a property update or poll function, an operator, a panel, a menu entry),
    even after unregistering it; the 5.3 module exits cleanly (versions between are untested,
    so before 5.0 the process ends here without Python's teardown).
    """
    import os
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    if bpy.app.version < (5, 0, 0):
        os._exit(int(status))
    sys.exit(int(status))
