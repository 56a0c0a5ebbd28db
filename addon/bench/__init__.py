# SPDX-License-Identifier: GPL-3.0-or-later
"""The bench frame: every ``python -m bumpkit bench <technique>`` writes one JSON report and
a PNG plot of error against seconds (format: docs/benchmarks.md).

A technique is a module listed in ``TECHNIQUES`` with
- ``ERROR_METRIC``: the metric plotted against seconds,
- ``RESOLUTION``: (width, height) of its renders, or ``None``,
- ``rows(quick)``: yields rows made with :func:`row`; ``quick`` must finish in ≤ 90 s;
- ``readme_tables(report)``: {name: Markdown table} from a report of this bench, the README's
  ``<!-- bench:TECHNIQUE-NAME -->`` blocks (``python -m bumpkit docs``);
- optionally ``PLOTS``: {file suffix: (metric, title, select(row) → bool)}, the plots drawn
  instead of the one of ``ERROR_METRIC`` over every row, or ``plot(report, png)``: its own plot.
Times are medians of repeated runs in one process (:func:`timed`); compare them as ratios.
"""

import importlib
import inspect
import json
import math
import os
import platform
import statistics
import time
import tracemalloc

from ..files import atomic_output

BACKENDS = ("numpy", "nodes", "osl", "blender", "truth")
MARKERS = {"numpy": "s", "nodes": "o", "osl": "^", "blender": "D", "truth": "*"}  # plot: shape = backend

# technique name → module (relative to this package); later techniques add themselves here.
TECHNIQUES = {
    "render": ".render_exact",
    "sps": ".sps",
    "dspatch": ".dspatch",
    "normals": ".normals",
    "pom": ".pom",
    "patterns": ".patterns",
    "brick": ".brick",
    "build": ".build",
    "cost": ".cost",
    "flakes": ".flakes",
    "cone": ".cone",
    "early_out": ".early_out",
    "lod": ".lod",
    "repeat": ".repeat",
}


def row(backend, variant, params, metrics, seconds, peak_mb=None):
    """One result row; ``metrics`` values must be finite numbers (NaN counts are metrics too)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r}: allowed are {', '.join(BACKENDS)}")
    for name, value in metrics.items():
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"metric {name}={value!r}: must be a finite number")
    result = {"backend": backend, "variant": variant, "params": dict(params),
              "metrics": dict(metrics), "seconds": float(seconds)}
    if peak_mb is not None:
        result["peak_mb"] = float(peak_mb)
    return result


def markdown_table(header, lines):
    """A Markdown table (README bench tables) of ``header`` cells and ``lines`` of cells."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(out + ["| " + " | ".join(line) + " |" for line in lines]) + "\n"


def figure(value, digits=3):
    """A README table's figure: ``digits`` significant digits (trailing zeros kept), below 1e-3
    in scientific notation, from 10**digits on as a whole number."""
    if value == 0:
        return "0"
    if abs(value) >= 10 ** digits:
        return f"{value:.0f}"
    if abs(value) < 1e-3:
        mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    return f"{value:#.{digits}g}".rstrip(".")


def timed(function, *, repeat=5, warmup=1):
    """Median wall time of ``function()`` over ``repeat`` runs after ``warmup``; and its last result."""
    for _ in range(warmup):
        function()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def peak_traced_mb(function):
    """Peak Python/numpy heap growth (MB, via tracemalloc) while ``function()`` runs; and its result."""
    tracemalloc.start()
    try:
        result = function()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 2**20, result


def machine():
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def blender_version():
    try:
        import bpy
    except ImportError:
        return None
    return bpy.app.version_string


def load(technique):
    if technique not in TECHNIQUES:
        raise ValueError(f"technique={technique!r}: allowed are {', '.join(sorted(TECHNIQUES))}")
    return importlib.import_module(TECHNIQUES[technique], __name__)


def run(technique, out, *, quick=False, plot=True, cases=None, rounds=1):
    """Run a technique's bench, write ``out`` (JSON) and ``out`` with ``.png``; return the report.
    ``cases``: only these cases, for techniques whose ``rows`` take ``cases`` (named in the report);
    ``rounds``: timed rounds, for techniques whose ``rows`` take ``rounds``."""
    module = load(technique)
    accepted = inspect.signature(module.rows).parameters
    if cases is not None and "cases" not in accepted:
        raise ValueError(f"--cases with technique={technique!r}: this bench has no cases to choose")
    if rounds != 1 and "rounds" not in accepted:
        raise ValueError(f"--rounds with technique={technique!r}: allowed only for the cost bench")
    options = {**({"cases": cases} if cases is not None else {}), **({"rounds": rounds} if rounds != 1 else {})}
    report = {"technique": technique, "blender": blender_version(),
              "resolution": list(module.RESOLUTION) if module.RESOLUTION else None,
              "quick": bool(quick), "machine": machine(), "error_metric": module.ERROR_METRIC,
              **({"cases": list(cases)} if cases is not None else {}),
              **({"rounds": rounds} if rounds != 1 else {}),
              "rows": list(module.rows(quick, **options))}
    write_report(report, out)
    if plot:
        plot_all(report, out)
    return report


def plot_all(report, out):
    """Draw the technique's plots next to ``out`` (the JSON report); returns their paths."""
    base = os.path.splitext(str(out))[0]
    module = load(report["technique"])
    if hasattr(module, "plot"):
        return [module.plot(report, f"{base}.png")]
    plots = getattr(module, "PLOTS", None) or {"": (report["error_metric"], None, None)}
    return [plot_report(report, f"{base}{suffix}.png", metric=metric, title=title, select=select)
            for suffix, (metric, title, select) in plots.items()]


def write_report(report, out):
    folder = os.path.dirname(str(out))
    if folder:
        os.makedirs(folder, exist_ok=True)
    with atomic_output(out) as tmp:
        tmp.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")


def plot_report(report, png, *, metric=None, title=None, select=None):
    """Error ``metric`` (default the report's) against seconds, log-log, one marker colour per
    backend and variant, over the rows ``select(row)`` accepts (default all).

    Needs matplotlib (installed by ``make setup``); returns ``None`` without it.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    metric = metric or report["error_metric"]
    series = {}
    for r in report["rows"]:
        if metric in r["metrics"] and (select is None or select(r)):
            series.setdefault((r["backend"], r["variant"]), []).append((r["seconds"], r["metrics"][metric]))
    figure, axes = plt.subplots(figsize=(9, 4.5), dpi=100)
    floor = 1e-9  # an exact zero cannot sit on a log axis
    variants = sorted({variant for _, variant in series})
    colours = plt.get_cmap("tab20" if len(variants) > 10 else "tab10")
    for (backend, variant), points in sorted(series.items()):  # a scatter: rows differ in several parameters
        axes.plot([p[0] for p in points], [max(p[1], floor) for p in points], MARKERS.get(backend, "o"),
                  color=colours(variants.index(variant) % colours.N), label=f"{backend} {variant}",
                  markersize=5, alpha=0.8)
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("seconds (median)")
    axes.set_ylabel(metric)
    quick = " (quick)" if report["quick"] else ""
    heading = f'{report["technique"]}{quick}' + (f": {title}" if title else "")
    axes.set_title(f'{heading}\nBlender {report["blender"]}, {report["machine"]}', fontsize=9)
    axes.grid(True, which="both", alpha=0.3)
    if series:  # beside the axes, where it hides no point
        axes.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    figure.tight_layout()
    with atomic_output(png) as tmp:
        figure.savefig(tmp, format="png")
    plt.close(figure)
    return png
