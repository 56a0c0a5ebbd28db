# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit bench dspatch``: DiamondSquare bake and EXR write times, as ratios.

Rows (backend ``numpy``): single patches of 257², 1025², 4097² and a patchmap of 64×64
patches of 33² (variant ``vectorised``), and the loop oracle of the tests at 257² and 1025²
(variant ``loop-oracle``; only where the source tree with ``tests/`` is present).
Metrics: ``bake_seconds`` (median), ``write_seconds`` (EXR, float32, ZIP; median),
``bake_write_seconds``, ``peak_mb`` (peak heap growth of the bake, tracemalloc),
``peak_over_output`` (that peak / the output array), ``randn_seconds`` (numpy drawing as
many float32 standard normals as the output has texels, in the same run) and
``ratio_to_randn`` = bake_seconds / randn_seconds: the work that cannot be avoided; the bake
and the draw are timed in turn (one call each per round, medians). The oracle rows time the
oracle, the vectorised bake of the same size and the draw in turn for ``pairs`` rounds:
``bake_seconds`` (oracle, median), ``vectorised_seconds`` (median) and ``vectorised_speedup``
(the median of the per-round ratios oracle / vectorised).
"""

import importlib.util
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import bench
from ..core import diamond_square as ds
from ..exr import write_exr

ERROR_METRIC = "ratio_to_randn"
RESOLUTION = None
SEED = 7
ROUGHNESS = ds.DEFAULT_ROUGHNESS

CASES = (  # (size, columns, rows)
    (257, 1, 1),
    (1025, 1, 1),
    (4097, 1, 1),
    (33, 64, 64),
)
ORACLE_SIZES = (257, 1025)
ORACLE_PAIRS = 3  # timed (oracle, vectorised) rounds per oracle size; the oracle takes seconds at 1025²


def _oracle():
    path = Path(__file__).resolve().parents[2] / "tests" / "dspatch_oracle.py"
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location("dspatch_oracle", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.diamond_square_loops


def _bake(size, columns, rows):
    return ds.diamond_square(size, np.random.default_rng(SEED), columns=columns, rows=rows, roughness=ROUGHNESS)


def _randn(count):
    return np.random.default_rng(SEED).standard_normal(count, dtype=np.float32)


def interleaved(functions, repeat, warmup=1):
    """Time ``functions`` in turn, one call each per round, for ``repeat`` rounds (after
    ``warmup`` untimed rounds), so that a change of machine load hits all of them alike.

    Returns, per function, the list of its wall times, and the last results.
    """
    results = [None] * len(functions)
    times = [[] for _ in functions]
    for round_ in range(warmup + repeat):
        for index, function in enumerate(functions):
            start = time.perf_counter()
            results[index] = function()
            if round_ >= warmup:
                times[index].append(time.perf_counter() - start)
    return times, results


def rows(quick, *, cases=CASES, oracle_sizes=ORACLE_SIZES):
    """The bench rows; ``cases`` (size, columns, rows) and ``oracle_sizes`` can be reduced."""
    repeat = 3 if quick else 7
    with tempfile.TemporaryDirectory(prefix="bumpkit-bench-dspatch-") as folder:
        for size, columns, rows_ in cases:
            texels = size * size * columns * rows_
            # the bake and the reference draw in turn, so that machine noise hits both alike
            (bake_times, randn_times), (heights, _) = interleaved(
                (lambda: _bake(size, columns, rows_), lambda: _randn(texels)), repeat)
            bake_seconds, randn_seconds = statistics.median(bake_times), statistics.median(randn_times)
            path = Path(folder) / f"dspatch_{size}_{columns}x{rows_}.exr"
            write_seconds, _ = bench.timed(lambda: write_exr(path, {"Y": heights}, compression="zip"),
                                           repeat=max(3, repeat // 2))
            peak_mb, _ = bench.peak_traced_mb(lambda: _bake(size, columns, rows_))
            output_mb = heights.nbytes / 2**20
            del heights
            yield bench.row("numpy", "vectorised", {"size": size, "count": f"{columns}x{rows_}", "texels": texels},
                            {"bake_seconds": bake_seconds, "write_seconds": write_seconds,
                             "bake_write_seconds": bake_seconds + write_seconds, "peak_mb": peak_mb,
                             "output_mb": output_mb, "peak_over_output": peak_mb / output_mb,
                             "randn_seconds": randn_seconds, "ratio_to_randn": bake_seconds / randn_seconds},
                            bake_seconds, peak_mb)
    oracle = _oracle()
    if oracle is None:
        return
    for size in oracle_sizes:
        amplitudes = ds.level_amplitudes(ds.level_count(size), roughness=ROUGHNESS)
        # the check is also the warm-up: then ORACLE_PAIRS timed rounds of (oracle, vectorised
        # bake, reference draw); the speed-up is the median of the per-round ratios
        heights = oracle(size, SEED, amplitudes=amplitudes)
        if heights.tobytes() != _bake(size, 1, 1).tobytes():
            raise RuntimeError(f"the loop oracle disagrees with the vectorised bake at {size}²")
        times, _ = interleaved((lambda: oracle(size, SEED, amplitudes=amplitudes), lambda: _bake(size, 1, 1),
                                lambda: _randn(size * size)), ORACLE_PAIRS, warmup=0)
        oracle_times, vectorised_times, randn_times = times
        seconds = statistics.median(oracle_times)
        vectorised_seconds = statistics.median(vectorised_times)
        randn_seconds = statistics.median(randn_times)
        speedup = statistics.median([o / v for o, v in zip(oracle_times, vectorised_times)])
        yield bench.row("numpy", "loop-oracle", {"size": size, "count": "1x1", "texels": size * size},
                        {"bake_seconds": seconds, "randn_seconds": randn_seconds,
                         "ratio_to_randn": seconds / randn_seconds, "pairs": len(oracle_times),
                         "vectorised_seconds": vectorised_seconds, "vectorised_speedup": speedup},
                        seconds)


def _case(params):
    columns, rows = params["count"].split("x")
    size = f'{params["size"]}²'
    return size if params["count"] == "1x1" else f"{columns} × {rows} patches of {size}"


def readme_tables(report):
    """{name: markdown table} of the README (block ``bench:dspatch-NAME``), from a report of this bench."""
    figure = bench.figure
    bakes = [[_case(r["params"]), figure(m["bake_seconds"]), figure(m["ratio_to_randn"]), figure(m["write_seconds"]),
              figure(m["bake_write_seconds"]), figure(m["peak_over_output"])]
             for r in report["rows"] if r["variant"] == "vectorised" for m in [r["metrics"]]]
    oracle = [[_case(r["params"]), figure(m["bake_seconds"]), figure(m["vectorised_seconds"]),
               figure(m["vectorised_speedup"]), str(m["pairs"])]
              for r in report["rows"] if r["variant"] == "loop-oracle" for m in [r["metrics"]]]
    return {"bakes": bench.markdown_table(["case", "bake s", "bake / the same number of normal draws",
                                           "ZIP write s", "bake + write s", "peak / output"], bakes),
            "oracle": bench.markdown_table(["case", "loop oracle s", "vectorised s",
                                            "oracle / vectorised (median of rounds)", "rounds"], oracle)}
