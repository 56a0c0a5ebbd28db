# SPDX-License-Identifier: GPL-3.0-or-later
"""Where a heightmap ray's stages go at grazing views (numpy): ``python -m bumpkit.addon.bench.grazing``.

The early-out bench's scenes (:mod:`.early_out`: a plane of one relief image under an orthographic
camera, 256² pixels, the exact bilinear cast as the truth) traced by the numpy reference
(``core.pom.trace``, which the node group and the OSL script match) on the same pixel-centre rays.
Per tracer: its p95 and p99 error in texels, marked where either is above linear 32 + secant's at
three digits (the bench's equal-error rule); the stages its rays pay before the hit
(``Trace.searched``: mean, 5th and 95th percentiles); the stages paid in a tree with the 8 stops of
``hit_stops`` (a ray pays every stage up to the first stop at or after its hit), with 8 stops
placed for the scene's rays (:func:`best_stops`) and with a stop after every stage (no tree pays fewer: the bound of linear search with early outs); and both as
the instruction model's share of the chain's instructions (:func:`instruction_share`).

The tracers: the chain with fewer secant steps, the cone skip with 1 to 4 cone steps over the
conservative cones and over relaxed ones whose directions are tracked out to ``RELAXED_RADIUS``
texels, a coarser linear grid with more secant steps, and the cone search. The backends build at
most 2 cone steps (``core.pom.CONE_SKIP_STEPS``); numpy runs the same loop for more here.
"""

import argparse
import contextlib
import math
import sys

import numpy as np

from ..core import cone as cone_core
from ..core import pom as core
from . import figure, markdown_table
from .cone import LINEAR, RESOLUTION
from .early_out import SCENES
from .pom import DEPTH, PLANE, REFINEMENTS, camera_rays, cast_bilinear, metrics, plane_hits, relief_named, \
    tangent_frame, to_tangent

# The instruction model (callgrind, ``python -m bumpkit.addon.bench.instructions``; docs/tracing.md,
# "Where the instructions go"): instructions per sample on Cycles CPU.
STAGE = 834            # one linear stage
OUTSIDE_STAGES = 8625  # what a ray of linear 32 + secant pays besides its stages (3 secant steps in it)
SECANT_STEP = 1016     # one secant step
CONE_SKIP_FIRST = 757  # the cone skip's first cone step
CONE_SKIP_NEXT = 1296  # each further cone step
CHAIN = 35322          # linear 32 + secant as one chain
RELAXED_RADIUS = 48    # texels within which the relaxed bake tracks the directions here (its default is 6)


def stages_paid(searched, stops, max_steps):
    """Stages (N,) int each ray pays in a tree with early outs after the stages ``stops``: every
    stage up to the first stop at or after the ray's hit, ``max_steps`` without one.
    ``searched`` (N,) int: the stages in which the ray still moved (``core.pom.Trace.searched``)."""
    ends = np.array(sorted(set(stops) | {max_steps}))
    return ends[np.searchsorted(ends, np.asarray(searched), side="left")]


def best_stops(searched, count, max_steps):
    """The ``count`` stops (sorted tuple, each 1 to ``max_steps - 1``) after which the rays of
    ``searched`` (N,) int pay the fewest stages on average in :func:`stages_paid`: a dynamic program
    over the stop positions, ``O(count · max_steps²)``."""
    rays = np.bincount(np.clip(np.asarray(searched), 0, max_steps), minlength=max_steps + 1)
    before = np.concatenate([[0], np.cumsum(rays)])  # before[k]: rays with searched < k

    def paying(low, stop):  # the stages paid by the rays with low < searched <= stop, ending at stop
        return stop * (before[stop + 1] - before[low + 1])

    # cost[j, k]: the least stages paid by the rays with searched <= k, the j-th stop at k (k = -1: none yet)
    cost, choice = {(0, -1): 0}, {}
    for j in range(1, count + 1):
        for k in range(j, max_steps):
            cost[j, k], choice[j, k] = min((cost[j - 1, prev] + paying(prev, k), prev)
                                           for prev in range(-1, k) if (j - 1, prev) in cost)
    ends = [(cost[count, k] + paying(k, max_steps), k) for k in range(count, max_steps)]
    if not ends:  # fewer stages than stops: a stop after every stage
        return tuple(range(1, max_steps))
    stops, k = [], min(ends)[1]
    for j in range(count, 0, -1):
        stops.append(k)
        k = choice[j, k]
    return tuple(sorted(stops))


def instruction_share(stages, secant_steps=3, cone_steps=0):
    """The instruction model's share of linear 32 + secant's chain for a ray paying ``stages``
    (mean) linear stages after ``cone_steps`` cone-skip steps, refined by ``secant_steps``."""
    outside = OUTSIDE_STAGES + (secant_steps - 3) * SECANT_STEP
    if cone_steps:
        outside += CONE_SKIP_FIRST + (cone_steps - 1) * CONE_SKIP_NEXT
    return (outside + STAGE * np.mean(stages)) / CHAIN


@contextlib.contextmanager
def _numpy_cone_steps(steps):
    """Let numpy's trace take ``steps`` cone-skip steps (the backends build 1 or 2)."""
    allowed = core.CONE_SKIP_STEPS
    core.CONE_SKIP_STEPS = tuple(range(1, max(steps, max(allowed)) + 1))
    try:
        yield
    finally:
        core.CONE_SKIP_STEPS = allowed


def scene_rays(name, view):
    """The bench scene's numpy inputs: (relief image (S, S), surface UVs (N, 2) and tangent-space
    views (N, 3) float32 of the rays that meet the plane, a function turning (N, 2) traced UVs and
    alphas into the bench's metrics against the exact cast)."""
    import bpy

    from .. import render
    from .pom import _clear_scene, framed_camera

    relief = relief_named(name)
    _clear_scene()
    plane = render.uv_plane(size=PLANE, name="Relief")
    camera, resolution = framed_camera("ortho", view, RESOLUTION[0] * RESOLUTION[1])
    bpy.context.view_layer.update()
    origins, directions = camera_rays(camera, *resolution)
    truth_uv, truth_hit = cast_bilinear(relief.image, origins, directions, depth=DEPTH)
    uv, covered, _ = plane_hits(origins, directions, plane, (PLANE, PLANE))
    view_vectors = to_tangent(-directions[covered], tangent_frame(plane)).astype(np.float32)
    edges = relief.edges()

    def measure(traced_uv, alpha):
        out_uv, out_alpha = np.zeros(uv.shape, np.float32), np.zeros(covered.shape, np.float32)
        out_uv[covered], out_alpha[covered] = traced_uv, alpha
        return metrics(out_uv, out_alpha, truth_uv, truth_hit.astype(np.float32), texels=relief.texels, edges=edges)

    return relief.image, uv[covered].astype(np.float32), view_vectors, measure


def tracers(image):
    """{name: (keyword arguments of ``core.pom.trace`` over the chain's, secant steps, cone steps)}."""
    steps, _, _, least = LINEAR
    conservative = core.bilinear_sampler(cone_core.cone_ratios(image, wrap=False), wrap=False)
    relaxed = core.bilinear_sampler(cone_core.cone_ratios(image, wrap=False, kind="relaxed",
                                                          exact_radius=RELAXED_RADIUS), wrap=False)
    out = {f"linear {steps} + secant (the chain)": ({}, 3, 0)}
    out.update({f"the same, {k} secant step{'s' * (k != 1)}": ({"refine_steps": k}, k, 0) for k in (2, 1)})
    out["the same, POM interpolation only"] = ({"refinement": "pom"}, 0, 0)
    for kind, cones in (("conservative", conservative), ("relaxed", relaxed)):
        for cone_steps in (1, 2, 3, 4) if kind == "conservative" else (1, 2):
            out[f"cone skip {cone_steps}, {kind}"] = ({"cone_skip": True, "sample_cone": cones,
                                                       "cone_skip_steps": cone_steps}, 3, cone_steps)
    unblended = core.bilinear_sampler(cone_core.cone_ratios(image, wrap=False, bilinear=False), wrap=False)
    for cone_steps in (1, 2):  # what the 3 × 3 narrowing for bilinear reads costs, and what it keeps safe
        out[f"cone skip {cone_steps}, conservative, not narrowed to its 3 × 3 neighbours"] = (
            {"cone_skip": True, "sample_cone": unblended, "cone_skip_steps": cone_steps}, 3, cone_steps)
    out["cone skip 2, conservative, 2 secant steps"] = ({"cone_skip": True, "sample_cone": conservative,
                                                         "cone_skip_steps": 2, "refine_steps": 2}, 2, 2)
    for coarse, secant in ((24, 4), (24, 5), (28, 4)):
        out[f"linear {coarse} (Min Steps {coarse // 4}) + {secant} secant steps"] = (
            {"max_steps": coarse, "min_steps": coarse // 4, "refine_steps": secant}, secant, 0)
    for cone_stages in (16, 20, 24):
        out[f"cone search {cone_stages} (Min Steps {cone_stages // 4}) + secant"] = (
            {"search": "cone", "sample_cone": conservative, "max_steps": cone_stages, "min_steps": cone_stages // 4},
            3, None)
    return out


def rising_slope_bound(image):
    """(S, S): the widest conservative cone a texel of ``image`` (S, S), row 0 on top, can have,
    1 / its steepest rise to one of its 8 neighbours (UV units per unit of height, at most
    ``cone.CONE_MAX``): the neighbour lies inside every wider cone. A relaxed cone may be wider where
    the surface keeps rising beyond the neighbour."""
    heights = np.asarray(image, np.float64)
    size = heights.shape[0]
    padded = np.pad(heights, 1, mode="edge")
    rise = np.max([(padded[1 + dy: 1 + dy + size, 1 + dx: 1 + dx + size] - heights) * size / np.hypot(dy, dx)
                   for dy, dx in cone_core.NEIGHBOURS], axis=0)
    return np.minimum(1 / np.maximum(rise, 1 / cone_core.CONE_MAX), cone_core.CONE_MAX)


def cone_line(name):
    """One line of the cone table: medians of the rising-slope bound and of the bakes' ratios."""
    image = relief_named(name).image
    bakes = [rising_slope_bound(image), cone_core.cone_ratios(image, wrap=False, bilinear=False),
             cone_core.cone_ratios(image, wrap=False),
             cone_core.cone_ratios(image, wrap=False, kind="relaxed", exact_radius=RELAXED_RADIUS, bilinear=False),
             cone_core.cone_ratios(image, wrap=False, kind="relaxed", exact_radius=RELAXED_RADIUS)]
    bound = np.isclose(bakes[1], bakes[0], rtol=1e-4).mean()
    return [name, *(f"{np.median(ratios):.3g}" for ratios in bakes), f"{100 * bound:.0f} %"]


CONE_HEADER = ["relief", "median 1 / steepest rise to a neighbour", "conservative, not narrowed", "conservative",
               f"relaxed within {RELAXED_RADIUS} texels, not narrowed", f"relaxed within {RELAXED_RADIUS} texels",
               "texels whose conservative cone is the neighbour bound"]


def scene_lines(name, view):
    """Table lines of one scene: one per tracer of :func:`tracers`."""
    from ...node_groups.pom import hit_stops

    image, uv, view_vectors, measure = scene_rays(name, view)
    steps, _, _, least = LINEAR
    chain = dict(depth=DEPTH, min_steps=least, max_steps=steps, refinement="secant",
                 refine_steps=REFINEMENTS["secant"], clamp_uv=True)
    sampler = core.bilinear_sampler(image, wrap=False)
    lines, limit = [], None
    for tracer, (changes, secant, cone_steps) in tracers(image).items():
        arguments = {**chain, **changes}
        with _numpy_cone_steps(arguments.get("cone_skip_steps", 1)):
            result = core.trace(sampler, uv, view_vectors, **arguments)
        measured = measure(result.uv, result.alpha)
        errors = [float(figure(measured[k])) for k in ("uv_error_texels_p95", "uv_error_texels_p99")]
        limit = limit or errors
        within = all(e <= bound for e, bound in zip(errors, limit))
        searched, max_steps = result.searched, arguments["max_steps"]
        hit = stages_paid(searched, hit_stops(max_steps), max_steps)
        placed = stages_paid(searched, best_stops(searched, 8, max_steps), max_steps)
        shares = "-" if cone_steps is None else \
            f"{instruction_share(hit, secant, cone_steps):.3f} / {instruction_share(searched, secant, cone_steps):.3f}"
        lines.append([name, f"{view:g}°", tracer, f"{figure(measured['uv_error_texels_p95'])} / "
                      f"{figure(measured['uv_error_texels_p99'])}{'' if within else ' ✗'}",
                      f"{searched.mean():.2f} ({np.percentile(searched, 5):.0f} to {np.percentile(searched, 95):.0f})",
                      f"{hit.mean():.2f} / {placed.mean():.2f} / {searched.mean():.2f}", shares])
    return lines


HEADER = ["relief", "view", "tracer", "p95 / p99 (texels)", "stages before the hit: mean (p5 to p95)",
          "stages paid: 8 hit stops / 8 stops placed for these rays / a stop at every stage", "instructions / the chain's: 8 hit stops / every stage"]


def parse_scenes(text):
    """``--scenes``: comma-separated ``relief:view`` pairs as [(relief, view degrees)], the view
    0 to below 90; ``ValueError`` naming the parameter otherwise."""
    scenes = []
    for pair in text.split(","):
        name, _, view = pair.strip().partition(":")
        try:
            degrees = float(view)
        except ValueError:
            degrees = math.nan
        if not name or not 0 <= degrees < 90:  # refuses NaN too
            raise ValueError(f"--scenes={text!r}: allowed are relief:view pairs, the view in degrees from 0 to "
                             f"below 90, e.g. fbm256:70")
        scenes.append((name, degrees))
    return scenes


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bumpkit.addon.bench.grazing",
                                     description="Stages paid and errors of the numpy tracers on the early-out "
                                                 "bench's scenes.")
    parser.add_argument("--scenes", default="all",
                        help="comma-separated relief:view pairs, e.g. fbm256:70 (default: the early-out bench's)")
    args = parser.parse_args(argv)
    try:
        scenes = SCENES if args.scenes == "all" else parse_scenes(args.scenes)
        from .. import render

        render.reset()
        lines = [line for name, view in scenes for line in scene_lines(name, view)]
    except ValueError as error:  # one line naming the parameter (an unknown relief included)
        parser.error(str(error))
    print(markdown_table(HEADER, lines))
    print()
    print(markdown_table(CONE_HEADER, [cone_line(name) for name in dict.fromkeys(name for name, _ in scenes)]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
