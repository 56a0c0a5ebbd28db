# SPDX-License-Identifier: GPL-3.0-or-later
"""Heightmap tracing (thesis §3.4-3.5): parallax occlusion mapping and relief mapping.

numpy reference, no ``bpy``; computed in float32 as the shaders do, in the same order.

Conventions
-----------
- Height: 1 is the top of the relief, 0 its deepest point. The height volume lies below the
  mesh surface when ``reference`` is 1 (the default); with a reference ``r`` in 0..1 the mesh
  surface cuts the volume at height ``r`` (``r = 0.5``: a mid-level plane, relief above and
  below the mesh).
- Tangent space: +X along U, +Y along V (the signed bitangent), +Z out of the surface.
  ``view`` is the unit vector from the surface point towards the eye, in tangent space.
- Parallax: the ray at height ``h`` reads the UV ``uv(h) = uv + (h - reference) · p`` with
  ``p = depth · view.xy / max(view.z, Z_MIN) / tile`` (UV units per unit of height).
  ``depth`` and ``tile`` share a length unit: UV units (``tile = (1, 1)``) or scene units
  (``tile`` = scene length of one UV unit along U and V).
- Shapes: ``uv`` (N, 2), ``view`` (N, 3), per-pixel arrays (N,). ``sample_height(uv)`` maps
  (N, 2) float32 UVs to (N,) float32 heights; tiling is the sampler's business, clamping
  (``clamp_uv=True``) the tracer's.

Search (one stage per step; the node graph unrolls ``max_steps`` stages)
-------------------------------------------------------------------------
``n = clamp(round(max + (min - max) · view.z), min, max)`` steps of ``Δ = 1/n``; the ray starts
at ``h = 1`` with ``f = h - H(uv(h))`` and each stage moves down by Δ while ``f > 0`` (above
the surface), never below 0, and freezes once ``f ≤ 0``. The bracket is then
``a = min(b + Δ, 1)`` (above) and ``b`` (at or below). Refinements:
``none`` (the hit is ``b``), ``pom`` (interpolate f between a and b, Tatarchuk),
``binary`` (k halvings of the bracket, the midpoint of the last one, relief mapping),
``secant`` (k regula-falsi steps keeping the bracket, then the interpolation; k = 0 is ``pom``).
Every interpolation is :func:`secant_point`, the line through (a, f(a)) and (b, f(b)) at f = 0
kept within [b, a], as Blender's Map Range node forms it (the node group's one node for it).

Cone search (``search="cone"``, cone step mapping): the same ``n`` and Δ, but each stage drops
by ``max(c·f / (c + s), CONE_MIN_STEP·Δ)``, with ``c`` the cone ratio read under the ray
(:mod:`.cone`) and ``s = |p|``; the bracket is ``a = min(b + w, 1)`` with ``w`` the last drop,
and the refinements follow unchanged.

Cone skip (``cone_skip=True``, linear search over a cone map): the cone step from the top,
``c·f / (c + s)`` at ``h = 1``, holds no surface, so the linear search starts on its own grid
``k = floor(drop / Δ)`` steps further down, at ``h = 1 - k·Δ``, keeping ``f`` of ``h = 1`` (> 0
whenever ``k`` ≥ 1). It reads at the linear search's own heights and finds the same bracket; it
moves the hit by roundings only, and the ray has hit ``k`` stages sooner, which an early-out
branch (``Go k``) turns into stages not run. With ``cone_skip_steps`` = 2 a second cone step
starts where the first ends, at ``h = 1 - d₁``, with its own read of ``f`` and ``c`` there (each
drop at least 0), and ``k = floor((d₁ + d₂) / Δ)``; ``f`` stays the one of ``h = 1``.

Spare stages (``spare_stages``): with fewer than ``max_steps`` linear steps, the stages left
after the hit either keep the state (``freeze``; the OSL loop simply stops there) or each
halve the bracket (``halve``, node graph option): a stage reads one height either way, at
``h - Δ`` while searching or at the bracket's midpoint ``b + w/2`` once frozen, and keeps the
half that holds the surface, so ``w`` shrinks from Δ by 2 per spare stage before the
refinement starts from ``a = min(b + w, 1)``. Written with arithmetic selects exactly as the
node stage computes them (``go`` = 1 searching, 0 frozen).

Why ``Z_MIN``: ``view.z`` → 0 at grazing views and ``p`` grows as ``1 / view.z``; Blender's
Math Divide only guards an exact 0, so a tiny ``view.z`` (or a negative one on back-facing
or bent normals) would give huge or flipped offsets. It is clamped to ``Z_MIN = 1e-3``
(≈ 89.94°) right where ``p`` is formed, in all three backends, and nowhere else.
"""

from dataclasses import dataclass, replace

import numpy as np

from .params import Param

Z_MIN = 1e-3          # clamp of the tangent-space view (and light) z before dividing by it
DENOM_MIN = 1e-8      # floor of the cone step's and the brick tracer's denominators
REFINEMENTS = ("none", "pom", "binary", "secant")
SPARE_STAGES = ("freeze", "halve")
SEARCHES = ("linear", "cone")
CONE_MIN_STEP = 0.35  # the cone search's least drop, in linear steps 1/n (chosen by the bench, addon/bench/pom.py)
TILE_MIN, TILE_MAX = 1e-9, 1e9  # the world length of one UV unit (tile size over the object's stretch)

# The parameters (group sockets, sidebar options, OSL metadata). Step counts are build-time
# options of the node group (stages) and inputs of the OSL script.
DEPTH = Param("Depth", 0.05, 0.0, 10.0, unit="UV units or scene units",
              description="depth of height 0 below height 1", keyword="depth", osl="Depth")
REFERENCE = Param("Reference", 1.0, 0.0, 1.0, unit="height",
                  description="height at which the mesh surface cuts the relief (1 = top, 0.5 = mid-level)",
                  keyword="reference", osl="Reference")
MIN_STEPS = Param("Min Steps", 8, 1, 256, unit="steps",
                  description="linear steps head-on; grazing views use up to the built maximum",
                  socket_type="NodeSocketInt", keyword="min_steps", osl="MinSteps")
STEPS = Param("Max Steps", 32, 1, 256, unit="steps", description="linear search steps at grazing views",
              socket_type="NodeSocketInt", keyword="max_steps", osl="MaxSteps")
REFINE_STEPS = Param("Refine Steps", 4, 0, 16, unit="steps", description="binary or secant refinement steps",
                     socket_type="NodeSocketInt", keyword="refine_steps", osl="RefineSteps")
SHADOW_STEPS = Param("Shadow Steps", 0, 0, 64, unit="steps", description="self-shadow samples (0 = off)",
                     socket_type="NodeSocketInt", keyword="shadow_steps", osl="ShadowSteps")
TILE_U = Param("Tile Size U", 1.0, 1e-6, 1e6, unit="object units",
               description="object-space length of one UV unit along U (scene depth units only)")
TILE_V = Param("Tile Size V", 1.0, 1e-6, 1e6, unit="object units",
               description="object-space length of one UV unit along V (scene depth units only)")
SHARPNESS = Param("Shadow Sharpness", 8.0, 0.0, 1e4, unit="1 / height",
                  description="penetration of the light ray into the relief that gives full shadow, inverted",
                  keyword="shadow_sharpness", osl="ShadowSharpness")
LOD_START = Param("LOD Start", 20.0, 0.0, 1e9, unit="scene units",
                  description="camera depth where the tracing starts fading to the plain surface UV", osl="LODStart")
LOD_LENGTH = Param("LOD Length", 10.0, 1e-6, 1e9, unit="scene units",
                   description="camera depth over which the fade runs", osl="LODLength")
LOD_TEXELS = Param("LOD Texels", 256.0, 1.0, 65536.0, unit="texels per UV unit",
                   description="footprint LOD: the relief's texels along one UV unit (its image's width)",
                   osl="LODTexels")
LOD_FOOTPRINT_START = Param("LOD Footprint Start", 1.0, 0.0, 1e6, unit="texels per pixel",
                            description="footprint LOD: where the tracing starts fading to the plain surface UV",
                            osl="LODFootprintStart")
LOD_FOOTPRINT_LENGTH = Param("LOD Footprint Length", 3.0, 1e-6, 1e6, unit="texels per pixel",
                             description="footprint LOD: the footprint range over which the fade runs",
                             osl="LODFootprintLength")
# 2·tan(fov/2) / pixels across: a 50 mm lens on a 36 mm sensor at 1920 pixels (the OSL script
# reads the footprint from its UV derivatives instead); driven from the scene camera (node_groups.pom)
LOD_PIXEL_SIZE = Param("LOD Pixel Size", 0.72 / 1920, 1e-9, 10.0, unit="scene units per unit of camera depth",
                       description="footprint LOD: a pixel's width at camera depth 1 (perspective camera)")
TEXEL_U = Param("Texel U", 1 / 256, 1e-6, 1.0, unit="UV units", description="normal: neighbour distance along U",
                osl="TexelU")
TEXEL_V = Param("Texel V", 1 / 256, 1e-6, 1.0, unit="UV units", description="normal: neighbour distance along V",
                osl="TexelV")
PARAMS = (DEPTH, REFERENCE, MIN_STEPS, STEPS, REFINE_STEPS, SHADOW_STEPS, TILE_U, TILE_V, SHARPNESS, LOD_START,
          LOD_LENGTH, LOD_TEXELS, LOD_FOOTPRINT_START, LOD_FOOTPRINT_LENGTH, LOD_PIXEL_SIZE, TEXEL_U, TEXEL_V)
# no fade; the parallax by camera depth; the parallax and the step count by texels per pixel;
# the step count alone by texels per pixel (the parallax kept)
LOD_MODES = ("off", "depth", "footprint", "footprint steps")
# The sidebar's depth: in UV units and at most one tile deep.
UV_DEPTH = replace(DEPTH, max=1.0, unit="UV units")

MAX_STEPS = STEPS.max
MAX_REFINE = REFINE_STEPS.max
MAX_SHADOW = SHADOW_STEPS.max
MAX_DEPTH = DEPTH.max
MAX_SHARPNESS = SHARPNESS.max

F = np.float32


def check_refinement(refinement):
    if refinement not in REFINEMENTS:
        raise ValueError(f"refinement={refinement!r}: allowed are {', '.join(REFINEMENTS)}")
    return refinement


def check_spare_stages(spare_stages):
    if spare_stages not in SPARE_STAGES:
        raise ValueError(f"spare_stages={spare_stages!r}: allowed are {', '.join(SPARE_STAGES)}")
    return spare_stages


def check_search(search):
    if search not in SEARCHES:
        raise ValueError(f"search={search!r}: allowed are {', '.join(SEARCHES)}")
    return search


def check_steps(min_steps, max_steps):
    for name, value in (("min_steps", min_steps), ("max_steps", max_steps)):
        if not (_whole(value) and 1 <= value <= MAX_STEPS):
            raise ValueError(f"{name}={value!r}: allowed is a whole number 1 to {MAX_STEPS}")
    if min_steps > max_steps:
        raise ValueError(f"min_steps={min_steps!r}: must not exceed max_steps={max_steps!r}")
    return int(min_steps), int(max_steps)


def _whole(value):
    """A whole number that is not a bool (``True`` is an int in Python, not a step count)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_count(name, value, high):
    if not (_whole(value) and 0 <= value <= high):
        raise ValueError(f"{name}={value!r}: allowed is a whole number 0 to {high}")
    return int(value)


def check_range(name, value, low, high, unit=""):
    allowed = f"allowed is {low:g} to {high:g}{' ' + unit if unit else ''}"
    if isinstance(value, (bool, np.bool_, str)):
        raise ValueError(f"{name}={value!r}: {allowed}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: {allowed}") from None
    if not (low <= value <= high):  # refuses NaN too
        raise ValueError(f"{name}={value!r}: {allowed}")
    return value


@dataclass
class Trace:
    """Result of :func:`trace`, per pixel (N,) or (N, 2) for ``uv``, float32.

    ``uv``: traced UV; ``height``: ray height at the hit (0..1); ``depth``: depth of the hit
    below the mesh surface, ``(reference - height) · depth`` in the depth unit; ``shadow``: 1 lit,
    0 shadowed (1 without a light); ``alpha``: 0 where a clamped ray left the 0..1 tile, else 1;
    ``steps``: the linear step count used (int32); ``searched``: the stages in which the ray
    still moved (int32, 0 to ``max_steps``; spare stages "freeze"): it has hit after stage k
    exactly when ``searched <= k``, the node group's "Go k" is ``searched > k``.
    """

    uv: np.ndarray
    height: np.ndarray
    depth: np.ndarray
    shadow: np.ndarray
    alpha: np.ndarray
    steps: np.ndarray
    searched: np.ndarray = None


def step_count(view_z, min_steps, max_steps, fade=None):
    """Linear steps for a (clamped) tangent-space view z: many at grazing views, few head-on;
    with ``fade`` (N,) 0..1 (footprint LOD) scaled by ``1 - fade``, rounded, at least 1."""
    z = np.maximum(np.asarray(view_z, F), F(Z_MIN))
    n = np.floor(F(min_steps - max_steps) * z + F(max_steps + 0.5))
    n = np.clip(n, min_steps, max_steps).astype(F)
    if fade is not None:
        n = np.maximum(np.floor(n * (F(1) - np.asarray(fade, F)) + F(0.5)), F(1)).astype(F)
    return n


def parallax(direction, depth, tile=(1.0, 1.0)):
    """UV offset per unit of height along a tangent-space ``direction`` (N, 3) → (N, 2).

    The one place where z is clamped (``Z_MIN``) and divided by.
    """
    d = np.asarray(direction, F)
    z = np.maximum(d[:, 2], F(Z_MIN))
    du = F(depth) * d[:, 0] / z / F(tile[0])
    dv = F(depth) * d[:, 1] / z / F(tile[1])
    return np.stack([du, dv], -1).astype(F)


def lod_fade(distance, start, length):
    """0 (full tracing) before ``start``, 1 (plain surface UV) after ``start + length``."""
    return np.clip((np.asarray(distance, F) - F(start)) / F(max(length, 1e-6)), 0, 1).astype(F)


def check_lod(lod):
    """The LOD mode of ``lod``: ``False``/``True`` stand for "off"/"depth" (``LOD_MODES``)."""
    if lod is False or lod is None:
        return "off"
    if lod is True:
        return "depth"
    if lod not in LOD_MODES:
        raise ValueError(f"lod={lod!r}: allowed are {', '.join(LOD_MODES)}")
    return lod


def texel_footprint(zdepth, view_z, pixel_size, tile_length, texels):
    """Texels of the relief one pixel covers along its footprint's long axis (N,), as the node
    group estimates it: the pixel's width at the camera depth, ``zdepth · pixel_size`` (scene
    units), stretched by the slant ``1 / max(view_z, Z_MIN)``, over the world length of one texel
    ``tile_length / texels``.

    ``zdepth`` (N,) camera depth (scene units); ``view_z`` (N,) tangent-space view z;
    ``pixel_size`` (:data:`LOD_PIXEL_SIZE`); ``tile_length`` (N,) or scalar, world length of one UV
    unit (the shorter of U and V); ``texels`` per UV unit (:data:`LOD_TEXELS`). The OSL script
    measures it from the UV's screen derivatives (:func:`uv_footprint`).
    """
    z = np.maximum(np.asarray(view_z, F), F(Z_MIN))
    world = (np.asarray(zdepth, F) * F(pixel_size) / z).astype(F)
    return (world / np.asarray(tile_length, F) * F(texels)).astype(F)


def uv_footprint(duv_dx, duv_dy, view_z, texels):
    """Texels per pixel along the footprint's long axis (N,) from the UV's screen derivatives
    (N, 2) each, as the OSL script reads them (``Dx(UV)``, ``Dy(UV)``): the longer of the two,
    stretched by the slant ``1 / max(view_z, Z_MIN)``, times ``texels`` per UV unit.

    Why the slant: Cycles keeps a ray's differential as one radius (a cone; "compact
    differentials" since Cycles 3.0, kernel/util/differential.h) and spreads it as two
    orthogonal vectors of that length in the surface plane, so its ``Dx(UV)`` and ``Dy(UV)``
    are the footprint across the view, the same on every slant; the footprint along the view
    is that over the slant, as in :func:`texel_footprint`.
    """
    dx = np.sqrt((np.asarray(duv_dx, F) ** 2).sum(-1))
    dy = np.sqrt((np.asarray(duv_dy, F) ** 2).sum(-1))
    z = np.maximum(np.asarray(view_z, F), F(Z_MIN))
    return (np.maximum(dx, dy) / z * F(texels)).astype(F)


def _clamp01(uv):
    return np.minimum(np.maximum(uv, F(0)), F(1))


def secant_point(a, fa, b, fb):
    """Where the line through (a, fa) and (b, fb) crosses f = 0, within [min(a, b), max(a, b)]:
    ``a + t·(b - a)`` with ``t = fa / (fa - fb)``, and ``min(a, b)`` clamped up from 0 where
    ``fa == fb`` (all (N,) float32, heights). This is Blender's Map Range node (linear, clamped)
    of the value 0 from [fa, fb] onto [a, b]: its factor ``(0 - fa) / (fb - fa)`` is ``t``
    exactly, and it gives 0 for an empty source range. With the bracket's signs (fa > 0 ≥ fb)
    ``t`` lies in [0, 1]; where they fail (a ray that starts under the surface) the clamp keeps
    the point in the bracket."""
    a, fa, b, fb = (np.asarray(v, F) for v in (a, fa, b, fb))
    span = (fa - fb).astype(F)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (fa / np.where(span != 0, span, F(1))).astype(F)
        m = np.where(span != 0, (a + t * (b - a)).astype(F), F(0))
    return np.clip(m, np.minimum(a, b), np.maximum(a, b)).astype(F)


def inside_tile(uv):
    """1 where ``uv`` (N, 2) lies in the closed 0..1 tile, else 0 (silhouette alpha)."""
    off = np.abs(uv - F(0.5)).max(-1)
    return (F(1) - (off > F(0.5)).astype(F)).astype(F)


def trace(sample_height, uv, view, *, depth=0.05, tile=(1.0, 1.0), reference=1.0, min_steps=8,
          max_steps=32, refinement="pom", refine_steps=4, clamp_uv=False, light=None,
          shadow_steps=0, shadow_sharpness=8.0, fade=None, spare_stages="freeze", search="linear",
          sample_cone=None, step_fade=None, cone_skip=False, cone_skip_steps=1):
    """Trace the view ray through the height volume; returns a :class:`Trace`.

    ``uv`` (N, 2) surface UVs; ``view`` (N, 3) unit tangent-space vectors towards the eye;
    ``depth`` ≥ 0 (UV or scene units, with ``tile``); ``reference`` in 0..1; ``refine_steps``
    k for binary and secant; ``clamp_uv`` clamps every read to the tile and sets ``alpha``;
    ``light`` (N, 3) or (3,) tangent-space direction towards the light (any length) with
    ``shadow_steps`` > 0 samples and ``shadow_sharpness`` (per unit height) gives ``shadow``;
    ``fade`` (N,) in 0..1 (see :func:`lod_fade`) scales the parallax down to plain UVs and
    ``step_fade`` (N,) in 0..1 the linear step count (:func:`step_count`; footprint LOD);
    ``spare_stages`` "freeze" or "halve" (see the module docstring); ``search`` "linear" or
    "cone" (cone step mapping, with ``sample_cone(uv)`` (N, 2) → (N,) the cone ratios of
    :mod:`.cone`, UV units per unit of height, read like the heights; see the module docstring);
    ``cone_skip`` (linear search, frozen spare stages, with ``sample_cone``): start the search below
    ``cone_skip_steps`` cone steps, each from where the last one ends (module docstring).
    """
    check_refinement(refinement)
    cone = check_search(search) == "cone"
    if cone and sample_cone is None:
        raise ValueError("search='cone' needs sample_cone: the cone ratios of the height (core.cone.cone_ratios)")
    if cone and spare_stages != "freeze":
        raise ValueError(f"spare_stages={spare_stages!r} with search='cone': allowed is 'freeze' (a cone search "
                         "keeps stepping until it crosses the surface)")
    halve = check_spare_stages(spare_stages) == "halve"
    if cone_skip and (cone or halve or sample_cone is None):
        raise ValueError("cone_skip=True: allowed only with search='linear', spare_stages='freeze' and sample_cone")
    cone_skip_steps = check_cone_skip_steps(cone_skip_steps)
    min_steps, max_steps = check_steps(min_steps, max_steps)
    depth = check_range("depth", depth, 0.0, MAX_DEPTH, "depth units")
    reference = check_range("reference", reference, 0.0, 1.0, "height")
    if len(tile) != 2:
        raise ValueError(f"tile={tile!r}: allowed are two lengths {TILE_MIN:g} to {TILE_MAX:g}")
    tile = tuple(check_range(f"tile[{i}]", value, TILE_MIN, TILE_MAX, "depth units") for i, value in enumerate(tile))
    refine_steps = check_count("refine_steps", refine_steps, MAX_REFINE)
    shadow_steps = check_count("shadow_steps", shadow_steps, MAX_SHADOW)
    shadow_sharpness = check_range("shadow_sharpness", shadow_sharpness, 0.0, MAX_SHARPNESS, "1 / height")
    fade, step_fade = (_check_fade(name, value, len(uv)) for name, value in (("fade", fade), ("step_fade", step_fade)))
    uv0 = np.asarray(uv, F)
    view = np.asarray(view, F)
    ref = F(reference)
    p = parallax(view, depth, tile)
    if fade is not None:
        p = (p * (F(1) - np.asarray(fade, F))[:, None]).astype(F)
    n = step_count(view[:, 2], min_steps, max_steps, step_fade)
    delta = (F(1) / n).astype(F)

    def at(h):
        return (uv0 + ((h - ref).astype(F)[:, None] * p)).astype(F)

    def read(h, sample=sample_height):
        point = at(h)
        if clamp_uv:
            point = _clamp01(point)
        return np.asarray(sample(point), F)

    height = read

    count = len(uv0)
    h = np.ones(count, F)
    f = (h - height(h)).astype(F)
    w = delta
    searched = np.zeros(count, np.int32)
    if cone_skip:
        s = np.sqrt(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]).astype(F)
        start, f_start, drops = h, f, np.zeros(count, F)
        for step in range(cone_skip_steps):
            c = read(start, sample_cone)
            drop = np.maximum((c * f_start / (c + s)).astype(F), F(0))  # cones are positive (cone.CONE_FLOOR)
            drops = (drops + drop).astype(F)
            if step + 1 < cone_skip_steps:  # the next step starts where this one ends
                start = (F(1) - drops).astype(F)
                f_start = (start - height(start)).astype(F)
        skipped = np.floor((drops / delta).astype(F)).astype(F)
        h = (F(1) - skipped * delta).astype(F)
    if cone:
        h, f, w, searched = _cone_search(lambda h: read(h, sample_cone), h, f, p, delta, height, max_steps)
    for _ in range(0 if cone else max_steps):
        go = (f > 0).astype(F)
        searched += go > 0
        if halve:
            half = (w * F(0.5)).astype(F)
            probe = np.maximum(h + half * (go * F(-3) + F(1)), F(0)).astype(F)  # h - Δ or b + w/2
            fp = (probe - height(probe)).astype(F)
            keep = ((fp > 0).astype(F) > go).astype(F)  # frozen and the midpoint above: b stays
            h, f = (keep * (h - probe) + probe).astype(F), (keep * (f - fp) + fp).astype(F)
            w = (go * half + half).astype(F)  # Δ while searching, halved once frozen
        else:
            h = np.maximum(h - delta * go, F(0)).astype(F)
            f = (h - height(h)).astype(F)
    b, fb = h, f
    if refinement == "none":
        hit = b
    elif refinement == "binary":
        a = np.minimum(b + w, F(1)).astype(F)
        c = ((a + b) * F(0.5)).astype(F)
        w = ((a - b) * F(0.5)).astype(F)
        for _ in range(refine_steps):
            above = ((c - height(c)) > 0).astype(F)
            w = (w * F(0.5)).astype(F)
            c = (c + w * (F(1) - F(2) * above)).astype(F)
        hit = c
    else:
        a = np.minimum(b + w, F(1)).astype(F)
        fa = (a - height(a)).astype(F)
        for _ in range(refine_steps if refinement == "secant" else 0):
            m = secant_point(a, fa, b, fb)
            fm = (m - height(m)).astype(F)
            above = fm > 0
            a, fa = np.where(above, m, a), np.where(above, fm, fa)
            b, fb = np.where(above, b, m), np.where(above, fb, fm)
        hit = secant_point(a, fa, b, fb)
    uv_hit = at(hit)
    alpha = inside_tile(uv_hit) if clamp_uv else np.ones(count, F)
    shadow = np.ones(count, F)
    if light is not None and shadow_steps > 0:
        shadow = self_shadow(sample_height, uv_hit, hit, light, depth=depth, tile=tile,
                             steps=shadow_steps, sharpness=shadow_sharpness, clamp_uv=clamp_uv)
    return Trace(uv=uv_hit, height=hit, depth=((ref - hit) * F(depth)).astype(F), shadow=shadow,
                 alpha=alpha, steps=n.astype(np.int32), searched=searched)


CONE_SKIP_STEPS = (1, 2)  # a third cone step saves fewer instructions than it costs (docs/tracing.md)


def check_cone_skip_steps(steps):
    """The cone skip's count of cone steps, one of ``CONE_SKIP_STEPS``; ``ValueError`` otherwise."""
    if isinstance(steps, bool) or steps not in CONE_SKIP_STEPS:
        raise ValueError(f"cone_skip_steps={steps!r}: allowed are {' and '.join(map(str, CONE_SKIP_STEPS))}")
    return int(steps)


def _check_fade(name, fade, count):
    """``fade`` as float32 (count,) in 0..1, or None; ``ValueError`` naming ``name`` otherwise."""
    if fade is None:
        return None
    fade = np.asarray(fade, F)
    if fade.shape != (count,) or not ((fade >= 0) & (fade <= 1)).all():  # refuses NaN too
        bad = fade[~((fade >= 0) & (fade <= 1))][:1] if fade.shape == (count,) else fade.shape
        raise ValueError(f"{name}={bad!r}: allowed is one value 0 to 1 per pixel, shape ({count},)")
    return fade


def _cone_search(cone_at, h, f, p, delta, height, stages):
    """Cone step mapping (Dummer 2006; conservative cones, :mod:`.cone`): while above the surface
    (``f > 0``) drop by ``c·f / (c + s)``, the largest drop that stays inside the cone of ratio
    ``c`` read under the ray (``s = |p|``: UV units the ray moves per unit of height), but at least
    ``CONE_MIN_STEP · Δ`` (a blended cone between texel centres is not conservative, and near the
    surface the cone steps shrink). Returns ``b``, ``f(b)``, the last drop ``w`` (the bracket) and
    the stages in which the ray moved (int32)."""
    s = np.sqrt(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]).astype(F)
    least = (delta * F(CONE_MIN_STEP)).astype(F)
    c = cone_at(h)
    w = least
    searched = np.zeros(len(h), np.int32)
    for _ in range(stages):
        go = (f > 0).astype(F)
        searched += go > 0
        drop = np.maximum(c * f / np.maximum(c + s, F(DENOM_MIN)), least).astype(F)
        below = np.maximum(h - drop * go, F(0)).astype(F)
        w = np.maximum(h - below, w - go).astype(F)  # the drop (w - 1 is less), or kept once frozen
        h = below
        f, c = (h - height(h)).astype(F), cone_at(h)
    return h, f, w, searched


def hit_normal(sample_height, uv_hit, *, scheme=4, texel=(1 / 256, 1 / 256), depth=0.05, tile=(1.0, 1.0)):
    """Tangent-space unit normals (N, 3) of the relief at the traced UVs ``uv_hit`` (N, 2).

    The relief is ``z = depth · h`` over a tile of ``tile = (lu, lv)`` lengths (the unit of
    ``depth``). The schemes of :func:`bumpkit.addon.core.normals.normal_at` work in UV units
    with one length along both axes, so the normal is taken in units of ``lu``: strength
    ``depth / lu``, heights read ``texel`` apart, and the V neighbours placed
    ``texel[1] · lv / lu`` away, their true distance (a stretch along V tilts the V slope alone).
    """
    from .normals import normal_at

    uv_hit = np.asarray(uv_hit, F)
    lu, lv = float(tile[0]), float(tile[1])
    if lu == lv:
        return normal_at(sample_height, uv_hit, scheme=scheme, texel=texel, strength=depth / lu)
    squeeze = np.array([1.0, lu / lv], F)  # back from the placed V distance to the read one

    def read(q):
        return sample_height((uv_hit + (q - uv_hit) * squeeze).astype(F))

    return normal_at(read, uv_hit, scheme=scheme, texel=(texel[0], texel[1] * lv / lu), strength=depth / lu)


def shadow_weights(steps):
    """Weight of shadow sample j = 1..S: near blockers count fully, far ones fade, (S - j + 1)/S."""
    return [F((steps - j + 1) / steps) for j in range(1, steps + 1)]


def self_shadow(sample_height, uv_hit, h_hit, light, *, depth, tile=(1.0, 1.0), steps=8, sharpness=8.0,
                clamp_uv=False):
    """Soft self-shadow factor (N,) from the hit towards ``light`` (tangent space, any length).

    March ``steps`` samples from the hit height up to the top along the light ray; the factor is
    ``1 - clamp(max_j (H_j - h_j) · sharpness · w_j, 0, 1)`` (the deepest weighted penetration of
    the light ray into the relief), and 0 when the light is below the horizon.
    """
    light = np.broadcast_to(np.asarray(light, F), (len(uv_hit), 3))
    length = np.sqrt((light * light).sum(-1)).astype(F)
    unit = (light / np.maximum(length, F(1e-20))[:, None]).astype(F)
    q = parallax(unit, depth, tile)
    rise = (F(1) - h_hit).astype(F)
    worst = np.zeros(len(uv_hit), F)
    for j, weight in enumerate(shadow_weights(steps), start=1):
        up = (rise * F(j / steps)).astype(F)
        point = (uv_hit + up[:, None] * q).astype(F)
        if clamp_uv:
            point = _clamp01(point)
        blocker = ((np.asarray(sample_height(point), F) - (h_hit + up)) * F(sharpness) * weight).astype(F)
        worst = np.maximum(worst, blocker)
    lit = (unit[:, 2] > 0).astype(F)
    return ((F(1) - np.clip(worst, 0, 1)) * lit).astype(F)


def bilinear_sampler(image, *, wrap=True):
    """A ``sample_height`` reading ``image`` (H, W) (row 0 at the top) like Blender's Linear.

    Texel centres at ``(i + 0.5) / W``; REPEAT (``wrap``) or EXTEND at the edges.
    """
    img = np.asarray(image, F)
    rows, cols = img.shape

    def sample(uv):
        x = uv[:, 0].astype(np.float64) * cols - 0.5
        y = (1.0 - uv[:, 1].astype(np.float64)) * rows - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        tx, ty = (x - x0).astype(F), (y - y0).astype(F)

        def index(i, size):  # each column (row) index once, for the two texels beside it
            return (np.mod(i, size) if wrap else np.clip(i, 0, size - 1)).astype(np.int64)

        left, right, up, down = index(x0, cols), index(x0 + 1, cols), index(y0, rows), index(y0 + 1, rows)
        top = img[up, left] * (1 - tx) + img[up, right] * tx
        bottom = img[down, left] * (1 - tx) + img[down, right] * tx
        return (top * (1 - ty) + bottom * ty).astype(F)

    return sample


def closest_sampler(image, *, wrap=True):
    """A ``sample_height`` reading the nearest texel of ``image`` (H, W), like Blender's Closest."""
    img = np.asarray(image, F)
    rows, cols = img.shape

    def sample(uv):
        ix = np.floor(uv[:, 0].astype(np.float64) * cols)
        iy = np.floor((1.0 - uv[:, 1].astype(np.float64)) * rows)
        ix = np.mod(ix, cols) if wrap else np.clip(ix, 0, cols - 1)
        iy = np.mod(iy, rows) if wrap else np.clip(iy, 0, rows - 1)
        return img[iy.astype(np.int64), ix.astype(np.int64)]

    return sample


DEMO_BLOCK = (F(0.55), F(0.85), F(0.15), F(0.45))  # the demo relief's block: x from, x to, y from, y to
DEMO_BLOCK_HEIGHT = F(0.7)


def _demo_tile(uv, tiles):
    """(x, y), each (N,): ``uv`` (N, 2) repeated ``tiles`` times per UV unit, in one repeat (0..1)."""
    uv = np.asarray(uv, F)
    if tiles != 1:
        uv = (uv * F(tiles)).astype(F)
    return (uv[:, 0] - np.floor(uv[:, 0])).astype(F), (uv[:, 1] - np.floor(uv[:, 1])).astype(F)


def _demo_dome_and_ramp(x, y):
    dx, dy = (x - F(0.3)).astype(F), (y - F(0.6)).astype(F)
    dome = np.clip(F(0.9) - (dx * dx + dy * dy) * F(6.0), 0, 1).astype(F)
    s = ((x + y) * F(2.0)).astype(F)
    ramp = (np.abs((s - np.floor(s)) * F(2.0) - F(1.0)) * F(0.15) + F(0.15)).astype(F)
    return dome, ramp


def demo_height(uv, tiles=1):
    """The demo relief of tests and benches, tiling: a smooth dome, a hard-edged block, a folded ramp.

    ``uv`` (N, 2) → (N,) float32, in the operation order of the node group and the OSL twin;
    ``tiles``: repeats of the relief per UV unit along U and V (the UV is scaled first).
    """
    x, y = _demo_tile(uv, tiles)
    dome, ramp = _demo_dome_and_ramp(x, y)
    x0, x1, y0, y1 = DEMO_BLOCK
    block = ((x > x0) & (x < x1) & (y > y0) & (y < y1)).astype(F) * DEMO_BLOCK_HEIGHT
    return np.maximum(np.maximum(dome, block), ramp).astype(F)


def demo_height_image(size):
    """The demo relief (one repeat) at the pixel centres of a ``size``² image, row 0 on top:
    (size, size) float32."""
    from .brick import pixel_centre_uv

    u, v = pixel_centre_uv(size, size)
    return demo_height(np.stack([u.ravel(), v.ravel()], -1)).reshape(size, size)


def demo_bake(size):
    """The bake the Parallax generator traces: (size, size, 2) float32 at the pixel centres of one
    repeat, row 0 on top. Channel 0 is the relief without its block (continuous, so a bilinear
    read follows it); channel 1 the signed distance to the block's edges (repeat units, > 0
    inside), whose bilinear read is exact along the straight edges, so the block keeps its hard
    walls (:func:`demo_bake_sampler`)."""
    from .brick import pixel_centre_uv

    u, v = pixel_centre_uv(size, size)
    x, y = _demo_tile(np.stack([u.ravel(), v.ravel()], -1), 1)
    dome, ramp = _demo_dome_and_ramp(x, y)
    x0, x1, y0, y1 = DEMO_BLOCK
    inside = np.minimum(np.minimum(x - x0, x1 - x), np.minimum(y - y0, y1 - y))
    return np.stack([np.maximum(dome, ramp), inside], -1).reshape(size, size, 2).astype(F)


def demo_bake_sampler(bake, tiles=1):
    """A ``sample_height`` reading :func:`demo_bake` like the generator's node group: both channels
    bilinear (EXTEND) within the repeat of the UV repeated ``tiles`` times, the block (height 0.7)
    where the distance is > 0. Reading within the repeat keeps the dome's cut at its edge
    (x = 0) as hard as the formula's, where a REPEAT read would blend the two sides."""
    smooth, inside = bilinear_sampler(bake[..., 0], wrap=False), bilinear_sampler(bake[..., 1], wrap=False)

    def sample(uv):
        x, y = _demo_tile(uv, tiles)
        q = np.stack([x, y], -1)
        return np.maximum(smooth(q), (inside(q) > 0).astype(F) * DEMO_BLOCK_HEIGHT).astype(F)

    return sample
