# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the early-out branches in Cycles (``bumpkit bench early_out``).

The cone bench's scenes (:mod:`.cone`: a plane of one relief image under an orthographic camera,
the exact bilinear cast as the truth, 256² pixels, the best of ``REPEAT`` renders in rounds) with
32 linear steps + secant (Min Steps 8) as one chain against the same tracer whose material is a
tree of Mix Shaders with factor "the ray has not hit after stage k" (``pom.early_out_shader``,
the stops of ``pom.early_out_stops``): Cycles skips the stages and refinements a ray's branch
does not use, and the image is the chain's, so the errors match and the figure is the time. Next
to them the cone search (conservative cones) at the stage count and Min Steps with which the cone
bench reached linear's p95 and p99 on the scene (``CONE_EQUAL``), as one chain and with the
branches after ``pom.early_out_stops`` of its stages.
"""

from . import figure, markdown_table
from .cone import LINEAR, RESOLUTION, scene_rows  # noqa: F401 (RESOLUTION: the bench frame reads it)

ERROR_METRIC = "uv_error_texels_p99"
SCENES = (("fbm256", 45.0), ("fbm256", 70.0), ("fbm1024", 45.0), ("fbm1024", 70.0), ("brick", 45.0),
          ("brick", 70.0))
REPEAT = 5
# (cone stages, Min Steps) per scene: the cheapest conservative cone rows of ``bench cone`` at or
# below linear 32 + secant's p95 and p99 (its table "cone-equal")
CONE_EQUAL = {("fbm256", 45.0): (8, 8), ("fbm256", 70.0): (24, 6), ("fbm1024", 45.0): (12, 12),
              ("fbm1024", 70.0): (24, 6), ("brick", 45.0): (12, 3), ("brick", 70.0): (24, 6)}


def variants(scene):
    from ...node_groups.pom import early_out_stops

    steps, search, kind, least = LINEAR
    cone_steps, cone_least = CONE_EQUAL[scene]
    cone = (cone_steps, "cone", "conservative", cone_least)
    return (LINEAR, (*LINEAR, early_out_stops(steps)), cone, (*cone, early_out_stops(cone_steps)))


def rows(quick):
    from .. import render

    render.reset()
    pixels = 64 * 64 if quick else RESOLUTION[0] * RESOLUTION[1]
    for name, view in SCENES[1:2] if quick else SCENES:
        yield from scene_rows(name, view, variants((name, view)), pixels=pixels, repeat=1 if quick else REPEAT)


def readme_tables(report):
    """{"equal": per scene, linear's chain and branches, and the cone search's chain and branches
    at the stage count of ``CONE_EQUAL``: p95 / p99 and seconds} (block ``bench:early_out-equal``)."""
    scenes = {}
    for r in report["rows"]:
        if r["backend"] == "nodes":
            p = r["params"]
            key = "plain" if r["variant"] == "plain UV" else (p["search"], bool(p.get("stops")))
            scenes.setdefault((p["relief"], p["view_deg"]), {})[key] = r
    lines = []

    def errors(*rows):  # one pair when the rows' errors are the same (branches render the chain's image)
        shown = [f'{figure(r["metrics"]["uv_error_texels_p95"])} / {figure(r["metrics"]["uv_error_texels_p99"])}'
                 for r in rows]
        return shown[0] if len(set(shown)) == 1 else " vs ".join(shown)

    for (relief, view), found in sorted(scenes.items()):
        chain, plain = found[("linear", False)], found["plain"]["seconds"]

        def ratio(r):  # render time over linear's chain, and the same less the plain UV's
            tracing = (r["seconds"] - plain) / max(chain["seconds"] - plain, 1e-9)
            return f'{r["seconds"] / chain["seconds"]:.2f} ({tracing:.2f})'

        line = [relief, f"{view:g}°", errors(chain, found[("linear", True)]), f'{chain["seconds"]:.3g} ({plain:.3g})',
                ratio(found[("linear", True)])]
        cone, early = found.get(("cone", False)), found.get(("cone", True))
        if cone and early:
            stages = f'{cone["params"]["steps"]} (min {cone["params"]["min_steps"]}), ' \
                f'stops {", ".join(map(str, early["params"]["stops"]))}'
            line += [stages, errors(cone, early), ratio(cone), ratio(early)]
        else:
            line += ["-"] * 4
        lines.append(line)
    header = ["relief", "view", "linear 32+secant p95 / p99", "linear s (plain UV s)",
              "linear branches (stops 8, 12, 16, 20) s / linear s (less the plain UV s)", "cone stages (Min Steps), stops",
              "cone p95 / p99", "cone chain s / linear s (less plain)", "cone branches s / linear s (less plain)"]
    return {"equal": markdown_table(header, lines)}
