# SPDX-License-Identifier: GPL-3.0-or-later
"""Bench of the early-out branches in Cycles (``bumpkit bench early_out``).

The cone bench's scenes (:mod:`.cone`: a plane of one relief image under an orthographic camera,
the exact bilinear cast as the truth, 256² pixels, the best of ``REPEAT`` renders in rounds) with
32 linear steps + secant (Min Steps 8) as one chain against the same tracer whose material is a
tree of Mix Shaders with factor "the ray has not hit after stage k" (``pom.early_out_shader``):
Cycles skips the stages and refinements a ray's branch does not use, and the image is the chain's,
so the errors match and the figure is the time. The stops: the first placement
(``pom.early_out_stops``) and the one the materials use (``pom.hit_stops``); each also with the
POM interpolation alone in every branch (no secant steps: other errors, which the table checks
against the chain's). Next to them the cone search (conservative cones) at the stage count and Min
Steps with which the cone bench reached linear's p95 and p99 on the scene (``CONE_EQUAL``), as one
chain and with the branches after ``pom.hit_stops`` of its stages; and the linear branches with the
cone skip (``pom.build``'s ``cone_skip``: the search starts below the first cone step, over the
conservative cone map), after the 4 and the 8 hit stops, and with two cone steps after the 8 (the
8 and the two cone steps also with POM alone).
"""

from . import figure, markdown_table
from .cone import LINEAR, RESOLUTION, scene_rows  # noqa: F401 (RESOLUTION: the bench frame reads it)

ERROR_METRIC = "uv_error_texels_p99"
SCENES = (("fbm256", 45.0), ("fbm256", 70.0), ("fbm1024", 45.0), ("fbm1024", 70.0), ("brick", 45.0),
          ("brick", 70.0))
REPEAT = 5
# every variant also rendered at 8 × 8 pixels: its time is what a render costs besides the pixels
# (mostly Cycles compiling the shader, which grows with the branches), so the time less it is
# what the tracing costs per pixel, the share that remains at many samples or pixels
FIXED_RESOLUTION = (8, 8)
# (cone stages, Min Steps) per scene: the cheapest conservative cone rows of ``bench cone`` at or
# below linear 32 + secant's p95 and p99 (its table "cone-equal")
CONE_EQUAL = {("fbm256", 45.0): (8, 8), ("fbm256", 70.0): (24, 6), ("fbm1024", 45.0): (12, 12),
              ("fbm1024", 70.0): (24, 6), ("brick", 45.0): (12, 3), ("brick", 70.0): (24, 6)}


def variants(scene):
    """The chains and branch trees of one scene: linear 32 + secant as one chain, with the first
    stops (``pom.early_out_stops``), the 4 of ``pom.hit_stops`` and its 8 (secant, and the POM
    interpolation alone); the cone search at ``CONE_EQUAL`` as one chain and with ``pom.hit_stops`` of its
    stages (secant, and POM alone); the linear branches with the cone skip after the 4 and the 8 hit
    stops (secant, and the 8 with POM alone) and with two cone steps after the 8 (secant, and POM
    alone; the last item of a variant: the skip's cone steps)."""
    from ...node_groups.pom import early_out_stops, hit_stops

    steps, search, kind, least = LINEAR
    cone_steps, cone_least = CONE_EQUAL[scene]
    cone = (cone_steps, "cone", "conservative", cone_least)
    return (LINEAR, (*LINEAR, early_out_stops(steps)), (*LINEAR, hit_stops(steps, 4)), (*LINEAR, hit_stops(steps)),
            (*LINEAR, hit_stops(steps), "pom"),
            cone, (*cone, hit_stops(cone_steps)), (*cone, hit_stops(cone_steps), "pom"),
            *((steps, search, "conservative", least, stops, refinement, cone_steps)
              for stops, refinement, cone_steps in ((hit_stops(steps, 4), "secant", 1), (hit_stops(steps), "secant", 1),
                                                    (hit_stops(steps), "secant", 2), (hit_stops(steps), "pom", 1),
                                                    (hit_stops(steps), "pom", 2))))


def rows(quick):
    from .. import render

    render.reset()
    pixels = 64 * 64 if quick else RESOLUTION[0] * RESOLUTION[1]
    for name, view in SCENES[1:2] if quick else SCENES:
        yield from scene_rows(name, view, variants((name, view)), pixels=pixels, repeat=1 if quick else REPEAT,
                              fixed_resolution=FIXED_RESOLUTION)


# the columns of the table after linear's chain: (search, stops, refinement, the cone skip's cone
# steps) and their headings
COLUMNS = ((("linear", "first", "secant", 0), "linear branches, first stops (8, 12, 16, 20)"),
           (("linear", "hit 4", "secant", 0), "linear branches, 4 hit stops (3, 8, 12, 18)"),
           (("linear", "hit", "secant", 0), "linear branches, hit stops (2, 5, 8, 10, 12, 14, 17, 21)"),
           (("linear", "hit", "pom", 0), "linear branches, hit stops, POM only"),
           (("cone", None, "secant", 0), "cone chain"),
           (("cone", "hit", "secant", 0), "cone branches, hit stops"),
           (("cone", "hit", "pom", 0), "cone branches, hit stops, POM only"),
           (("linear", "hit 4", "secant", 1), "linear branches, cone skip, 4 hit stops"),
           (("linear", "hit", "secant", 1), "linear branches, cone skip, hit stops"),
           (("linear", "hit", "secant", 2), "linear branches, cone skip 2 steps, hit stops"),
           (("linear", "hit", "pom", 1), "linear branches, cone skip, hit stops, POM only"),
           (("linear", "hit", "pom", 2), "linear branches, cone skip 2 steps, hit stops, POM only"))


def _key(r):
    from ...node_groups.pom import early_out_stops, hit_stops

    p = r["params"]
    stops = tuple(p.get("stops", ()))
    placement = None if not stops else "first" if stops == early_out_stops(p["steps"]) else \
        "hit 4" if stops == hit_stops(p["steps"], 4) else "hit"
    return p["search"], placement, p["refinement"], p.get("cone_skip_steps", 1) if p.get("cone_skip") else 0


def _table(report, seconds, less):
    """Per scene, linear 32 + secant's chain (p95 / p99, ``seconds``) and every other variant's
    ``seconds`` over the chain's, with in brackets the same less ``less`` (the plain UV's row), marked
    where its p95 or p99 is above the chain's at the table's three digits, and the cheapest at or
    below both."""
    scenes = {}
    for r in report["rows"]:
        if r["backend"] == "nodes":
            p = r["params"]
            key = "plain" if r["variant"] == "plain UV" else _key(r)
            scenes.setdefault((p["relief"], p["view_deg"]), {})[key] = r
    lines = []
    for (relief, view), found in sorted(scenes.items()):
        chain, plain = found[("linear", None, "secant", 0)], less(found["plain"])
        m = chain["metrics"]

        def within(r):  # the bench's equal-error rule: p95 and p99 at most the chain's, as the table shows
            # them (three digits: the cone skip moves the hit by roundings of h)
            return all(float(figure(r["metrics"][k])) <= float(figure(m[k]))
                       for k in ("uv_error_texels_p95", "uv_error_texels_p99"))

        def ratio(r):
            rest = (seconds(r) - plain) / max(seconds(chain) - plain, 1e-9)
            return f'{seconds(r) / seconds(chain):.2f} ({rest:.2f})'

        line = [relief, f"{view:g}°", f'{figure(m["uv_error_texels_p95"])} / {figure(m["uv_error_texels_p99"])}',
                f'{seconds(chain):.3g} ({plain:.3g})']
        for key, _ in COLUMNS:
            r = found.get(key)
            line.append("-" if r is None else ratio(r) + ("" if within(r) else " ✗"))
        matching = [(seconds(r), heading) for key, heading in COLUMNS if (r := found.get(key)) and within(r)]
        best = min(matching, default=None)
        line.append(f"{best[0] / seconds(chain):.2f}: {best[1]}" if best else "none")
        lines.append(line)
    return lines


def readme_tables(report):
    """{"equal": per scene, the render times (wall) over linear's chain, in brackets less the plain
    UV's; "cpu": the same of the CPU times; "pixels": of the CPU times less each variant's 8 × 8
    render (``FIXED_RESOLUTION``)} (blocks ``bench:early_out-equal``, ``-cpu``, ``-pixels``)."""
    headings = [f"{heading} / linear" for _, heading in COLUMNS]
    measures = {"equal": ("s", lambda r: r["seconds"]),
                "cpu": ("CPU s", lambda r: r["params"]["cpu_seconds"]),
                "pixels": ("CPU s less 8² px", lambda r: r["params"]["cpu_seconds"] - r["params"]["fixed_cpu_seconds"])}
    rows = [r for r in report["rows"] if r["backend"] == "nodes"]
    tables = {}
    for name, (unit, seconds) in measures.items():
        if name != "equal" and not all("fixed_cpu_seconds" in r["params"] for r in rows):
            continue  # a report from before the CPU times and the small renders
        header = ["relief", "view", "linear 32+secant p95 / p99", f"linear {unit} (plain UV's)",
                  *(f"{h} (less plain)" for h in headings), "best at ≤ p95 and p99"]
        tables[name] = markdown_table(header, _table(report, seconds, seconds))
    return tables
