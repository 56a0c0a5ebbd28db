# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the linear search's early-out branches in Cycles (``bumpkit bench early_out``).

The cone bench's scenes (:mod:`.cone`: a plane of one relief image under an orthographic camera,
the exact bilinear cast as the truth, 256² pixels, the best of ``REPEAT`` renders in rounds) with
32 linear steps + secant (Min Steps 8) as one chain against the same tracer whose material is a
tree of Mix Shaders with factor "the ray has not hit after stage k" (``pom.early_out_shader``,
the stops of ``pom.early_out_stops``): Cycles skips the stages and refinements a ray's branch
does not use, and the image is the chain's, so the errors match and the figure is the time.
"""

from . import figure, markdown_table
from .cone import LINEAR, RESOLUTION, scene_rows  # noqa: F401 (RESOLUTION: the bench frame reads it)

ERROR_METRIC = "uv_error_texels_p99"
SCENES = (("fbm256", 45.0), ("fbm256", 70.0), ("fbm1024", 45.0), ("fbm1024", 70.0), ("brick", 45.0),
          ("brick", 70.0))
REPEAT = 5


def variants():
    from ...node_groups.pom import early_out_stops

    steps, search, kind, least = LINEAR
    return (LINEAR, (steps, search, kind, least, early_out_stops(steps)))


def rows(quick):
    from .. import render

    render.reset()
    pixels = 64 * 64 if quick else RESOLUTION[0] * RESOLUTION[1]
    for name, view in SCENES[1:2] if quick else SCENES:
        yield from scene_rows(name, view, variants(), pixels=pixels, repeat=1 if quick else REPEAT)


def readme_tables(report):
    """{"equal": per scene, the chain's and the branches' p95 / p99 and seconds} (block
    ``bench:early_out-equal``)."""
    scenes = {}
    for r in report["rows"]:
        if r["backend"] == "nodes":
            scenes.setdefault((r["params"]["relief"], r["params"]["view_deg"]), {})[
                "early" if r["params"].get("stops") else r["params"]["search"] if r["variant"] != "plain UV"
                else "plain"] = r
    lines = []
    for (relief, view), found in sorted(scenes.items()):
        chain, early, plain = found["linear"], found["early"], found["plain"]["seconds"]

        def errors(r):
            return f'{figure(r["metrics"]["uv_error_texels_p95"])} / {figure(r["metrics"]["uv_error_texels_p99"])}'

        tracing = (early["seconds"] - plain) / max(chain["seconds"] - plain, 1e-9)
        lines.append([relief, f"{view:g}°", errors(chain), errors(early), ", ".join(map(str, early["params"]["stops"])),
                      f'{chain["seconds"]:.3g} ({plain:.3g})', f'{early["seconds"]:.3g}',
                      f'{early["seconds"] / chain["seconds"]:.2f} ({tracing:.2f})'])
    header = ["relief", "view", "chain p95 / p99", "branches p95 / p99", "stops", "chain s (plain UV s)",
              "branches s", "branches s / chain s (less the plain UV s)"]
    return {"equal": markdown_table(header, lines)}
