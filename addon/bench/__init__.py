# SPDX-License-Identifier: GPL-3.0-or-later
"""The bench frame: every ``python -m bumpkit bench <technique>`` writes one JSON report and
a PNG plot of error against seconds (format: see the README, "Benchmarks").

A technique is a module listed in ``TECHNIQUES`` with
- ``ERROR_METRIC``: the metric plotted against seconds,
- ``RESOLUTION``: (width, height) of its renders, or ``None``,
- ``rows(quick)``: yields rows made with :func:`row`; ``quick`` must finish in ≤ 90 s.
Times are medians of repeated runs in one process (:func:`timed`); compare them as ratios.
"""

import importlib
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
    "cost": ".cost",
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


def run(technique, out, *, quick=False, plot=True):
    """Run a technique's bench, write ``out`` (JSON) and ``out`` with ``.png``; return the report."""
    module = load(technique)
    report = {"technique": technique, "blender": blender_version(),
              "resolution": list(module.RESOLUTION) if module.RESOLUTION else None,
              "quick": bool(quick), "machine": machine(), "error_metric": module.ERROR_METRIC,
              "rows": list(module.rows(quick))}
    write_report(report, out)
    if plot:
        plot_report(report, os.path.splitext(str(out))[0] + ".png")
    return report


def write_report(report, out):
    folder = os.path.dirname(str(out))
    if folder:
        os.makedirs(folder, exist_ok=True)
    with atomic_output(out) as tmp:
        tmp.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")


def plot_report(report, png):
    """Error metric against seconds, log-log, one marker colour per backend and variant.

    Needs matplotlib (installed by ``make setup``); returns ``None`` without it.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    metric = report["error_metric"]
    series = {}
    for r in report["rows"]:
        if metric in r["metrics"]:
            series.setdefault((r["backend"], r["variant"]), []).append((r["seconds"], r["metrics"][metric]))
    figure, axes = plt.subplots(figsize=(7, 4.5), dpi=100)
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
    axes.set_title(f'{report["technique"]}{quick}: Blender {report["blender"]}, {report["machine"]}', fontsize=9)
    axes.grid(True, which="both", alpha=0.3)
    if series:
        axes.legend(fontsize=7)
    figure.tight_layout()
    with atomic_output(png) as tmp:
        figure.savefig(tmp, format="png")
    plt.close(figure)
    return png
