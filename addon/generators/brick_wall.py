# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar generator "Brick Wall": the material of ``node_groups/brick_wall.py`` with the
procedural brick's parameters, the tracer's and the wall's own."""

from dataclasses import replace

from ...node_groups import brick_wall as wall
from ...node_groups.pom import use_repeat_zone
from ..core import brick as brick_core
from ..core import pom as pom_core
from ..core.params import Param
from .. import compat
from . import Choice, Generator
from .materials import POM_SEARCH

MAX_STEPS = pom_core.STEPS
MIN_STEPS = replace(pom_core.MIN_STEPS, description="linear search steps head-on")
SHADOW_STEPS = pom_core.SHADOW_STEPS
BAKE_SIZES = ("512", "1024", "2048")
CAMERA_RAYS_ONLY = Param("Camera Rays Only", False, 0, 1, socket_type="NodeSocketBool",
                         description="Cycles: reflections and bounced light see the bricks untraced (faster "
                                     "where much indirect light hits the wall)")
HEIGHT = Choice("Height", (("PROCEDURAL", "Procedural", "trace the brick procedure itself (exact at any size)"),
                           *((size, f"Baked {size}²", f"trace the brick height baked into a {size}² float image: "
                                                      "one texture read per step") for size in BAKE_SIZES)),
                "PROCEDURAL", "what each tracing step reads")
SEARCH = replace(POM_SEARCH, description="how a baked height is searched (the procedural one: linearly)")
TRACING = Choice("Tracing", (("AUTO", "Auto", "exact bricks where they apply (Bevel 0, procedural height), else steps"),
                             ("EXACT", "Exact bricks", "intersect the ray with each brick's plane: exact hits, walls "
                                                       "and normals, a few cell steps (Bevel 0, procedural height)"),
                             ("STEPS", "Steps", "linear search with refinement through any height (bevel, bakes)")),
                 "AUTO", "how the view ray finds the bricks")


def tracing(values):
    """The tracer that runs for ``values``, "exact" or "steps", its self-shadow samples, and why
    (the sidebar's note: one line more where Cycles' shader stack before 5.2 changed them)."""
    baked = values.get(HEIGHT.name, HEIGHT.default) != "PROCEDURAL"
    refusal = wall.exact_tracing_refusal({"bevel": values.get("Bevel", 0.0)}, bake_size=int(baked))
    chosen = values.get(TRACING.name, TRACING.default)
    shadow_steps = int(values.get(SHADOW_STEPS.name, SHADOW_STEPS.default))
    if chosen == "STEPS" or refusal:
        why = "linear search and refinement" if chosen == "STEPS" else \
            "exact bricks need Bevel 0 and the procedural height"
        kind, note, cells = "steps", f"Tracing: steps ({why})", None
    else:
        cells = wall.exact_cell_steps(values[wall.DEPTH.name], brick_core.keyword_values(values))
        kind, note = "exact", f"Tracing: exact bricks, {cells} cell steps (exact up to {wall.EXACT_VIEW_DEG:g}°)"
    camera_rays_only = bool(values.get(CAMERA_RAYS_ONLY.name, CAMERA_RAYS_ONLY.default))
    tracer = "heightmap" if baked else "exact brick" if kind == "exact" else "brick steps"
    fitting = compat.cycles_stack_shadow_steps(tracer, cells, shadow_steps, camera_rays_only)
    if kind == "exact" and fitting != shadow_steps:
        steps_fitting = compat.cycles_stack_shadow_steps("brick steps", None, shadow_steps, camera_rays_only)
        if fitting is None or (chosen == "AUTO" and steps_fitting == shadow_steps):
            shadows = f" and {shadow_steps} shadow steps" if fitting is not None else ""
            kind, note = "steps", (f"Tracing: steps; exact bricks' {cells} cell steps{shadows} do not fit: "
                                   f"{compat.CYCLES_STACK_REASON}")
            fitting = steps_fitting
    if fitting != shadow_steps:
        note += f"; Shadow Steps {shadow_steps} → {fitting}: {compat.CYCLES_STACK_REASON} for more"
    return kind, fitting, note


def _validate(values, backend):
    if values[TRACING.name] == "EXACT":
        refusal = wall.exact_tracing_refusal({"bevel": values["Bevel"]},
                                             bake_size=0 if values[HEIGHT.name] == "PROCEDURAL" else 1)
        if refusal:
            raise ValueError(f"Tracing='EXACT': {refusal}")


def _shown(values):
    steps_only = {MIN_STEPS.name, MAX_STEPS.name, wall.TEXEL.name} if tracing(values)[0] == "exact" else set()
    return {option.name for option in GENERATORS[0].options} - steps_only


def _build(material, values, backend, light):
    brick = brick_core.keyword_values(values)
    kind, shadow_steps, note = tracing(values)
    search = values[SEARCH.name] if values[HEIGHT.name] != "PROCEDURAL" else "linear"
    wall.build_brick_wall(
        material, depth=values[wall.DEPTH.name],
        min_steps=min(int(values[MIN_STEPS.name]), int(values[MAX_STEPS.name])),
        max_steps=int(values[MAX_STEPS.name]), self_shadow=shadow_steps > 0, shadow_steps=max(shadow_steps, 1),
        brick_roughness=values[wall.BRICK_ROUGHNESS.name], mortar_roughness=values[wall.MORTAR_ROUGHNESS.name],
        texel=values[wall.TEXEL.name], light=light,
        bake_size=0 if values[HEIGHT.name] == "PROCEDURAL" else int(values[HEIGHT.name]),
        camera_rays_only=bool(values[CAMERA_RAYS_ONLY.name]), uv_map="",  # "": the object's active UV map
        search=search, tracing=kind, repeat_zone=use_repeat_zone(search), **brick)
    material["bumpkit_note"] = note


# The sidebar's brick at the scale of the objects of a new file (the node group keeps the thesis'
# values): a 2 m cube face spans 0.25 UV, so 24 × 60 bricks per tile are about 33 × 13 cm there
# (26 × 5 cm on a UV sphere of radius 1 m); joints of one width look like laid brick. The mortar
# (at 1 - Mortar Depth) lies half a bed joint (0.1 of a 1/60 UV row) below the brick tops: a recess
# deeper than the joint is wide hides the mortar from oblique views, and the joints then show only
# the bricks' side faces, lit (light strips) or in their own shadow (dark slits).
SIDEBAR_DEFAULTS = {"Bricks X": 24.0, "Bricks Y": 60.0, "Equal Joints": True, "Color Variance": 0.04,
                    "Depth": 0.0015}


def _sidebar(params):
    return tuple(replace(p, default=SIDEBAR_DEFAULTS[p.name]) if p.name in SIDEBAR_DEFAULTS else p for p in params)

GENERATORS = (Generator(
    key="brick_wall", label="Brick Wall",
    description="Procedural brick ray-traced in the shader (exactly at Bevel 0, else by parallax occlusion "
                "mapping): per-brick colour, mortar colour and "
                "roughness, optional self-shadow",
    options=(*_sidebar((*brick_core.PARAMS, wall.DEPTH)), MIN_STEPS, MAX_STEPS, SHADOW_STEPS, wall.BRICK_ROUGHNESS,
             wall.MORTAR_ROUGHNESS, wall.TEXEL, HEIGHT, SEARCH, TRACING, CAMERA_RAYS_ONLY),
    build=_build, validate=_validate, shown=_shown, uses_light=True, icon="MOD_BUILD"),)
