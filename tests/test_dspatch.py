# SPDX-License-Identifier: GPL-3.0-or-later
"""DiamondSquare core (thesis §2.5, §4.4): borders, determinism, level consistency, variance
per level, Formula 4.2, the loop oracle, memory, and the checks of bad input."""

import hashlib
import re
import tracemalloc

import numpy as np
import pytest
from dspatch_oracle import diamond_square_loops

from bumpkit.addon.core import diamond_square as ds
from bumpkit.addon.core import patchmap as pm

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def bake(size, seed=7, **options):
    return ds.diamond_square(size, np.random.default_rng(seed), **options)


def patches(heights, size):
    """(count, n, n) array of the patches, in patch order k."""
    grid = ds.patch_view(heights, size)
    return grid.transpose(0, 2, 1, 3).reshape(-1, size, size)


def test_zero_border_every_patch_border_is_exactly_zero():
    heights = bake(17, columns=5, rows=3)
    assert heights.shape == (3 * 17, 5 * 17) and heights.dtype == np.float32
    every = patches(heights, 17)
    for ring in (every[:, 0, :], every[:, -1, :], every[:, :, 0], every[:, :, -1]):
        assert np.all(ring == 0.0)
    interior = every[:, 1:-1, 1:-1]
    assert np.count_nonzero(interior) == interior.size  # every interior texel got a random term


def test_wrap_first_and_last_rows_and_columns_are_equal():
    heights = bake(65, border="wrap", columns=2, rows=2)
    for p in patches(heights, 65):
        assert np.array_equal(p[0], p[-1]) and np.array_equal(p[:, 0], p[:, -1])
        assert np.count_nonzero(p) > 0.99 * p.size


def _neighbour_differences(image, axis):
    return np.abs(np.diff(image.astype(np.float64), axis=axis))


def test_wrap_tiles_without_seam():
    """Tile the period (n−1)² of wrap patches 2×2; the steps across the seam must look like the
    steps across the centre line of a tile (the same lattice role: both lines are next to a
    line of the coarsest grid). As a control, tiles of two different patches side by side do
    show a seam. Tolerance: the ratio of mean |step| seam/centre within 0.8 … 1.25 over 32
    patches of 129² (8192 steps per direction); the control must exceed 1.3."""
    n = 129
    every = patches(bake(n, seed=3, border="wrap", columns=8, rows=4), n)

    def ratio(tiles):
        seam, centre = [], []
        for first, second in tiles:
            for axis in (0, 1):
                tiled = np.concatenate([first[:-1, :-1], second[:-1, :-1]], axis=axis)
                steps = _neighbour_differences(tiled, axis)
                line = (lambda i: steps[i - 1]) if axis == 0 else (lambda i: steps[:, i - 1])
                seam.append(line(n - 1))           # last texel of one tile → first of the next
                centre.append(line((n - 1) // 2))  # inside a tile
        return np.mean(np.concatenate(seam)) / np.mean(np.concatenate(centre))

    same = ratio([(p, p) for p in every])
    different = ratio([(every[i], every[(i + 1) % len(every)]) for i in range(len(every))])
    assert 0.8 <= same <= 1.25, same
    assert different > 1.3, different  # the measure can see a seam


def test_wrap_square_step_reaches_across_the_border():
    """A square point on row 0 averages with the last centre row (indices modulo n − 1)."""
    n = 5
    amps = (1.0, 0.0)  # level 2 adds no noise, so its values are plain averages
    h = bake(n, seed=11, border="wrap", amplitudes=amps).astype(np.float64)
    # (0, 1) at level 2: left (0,0), right (0,2), up (−1,1) ≡ (3,1), down (1,1)
    expected = (h[0, 0] + h[0, 2] + h[3, 1] + h[1, 1]) / 4
    assert h[0, 1] == pytest.approx(expected, abs=1e-6)
    assert h[4, 1] == h[0, 1]


def test_same_seed_same_bits_other_seed_or_patch_differs():
    a = bake(33, seed=7, columns=4, rows=4)
    b = bake(33, seed=7, columns=4, rows=4)
    c = bake(33, seed=8, columns=4, rows=4)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)
    every = patches(a, 33)
    for i in range(len(every)):
        for j in range(i):
            assert not np.array_equal(every[i], every[j])


def test_stream_is_stable_across_numpy_versions():
    """The determinism contract: these digests hold on numpy 1.26 (bpy 4.2) and 2.3 (bpy 5.3)."""
    digests = {border: hashlib.sha256(bake(33, seed=7, columns=2, rows=3, border=border,
                                            roughness=0.55).tobytes()).hexdigest()[:16]
               for border in ds.BORDERS}
    assert digests == {"zero": "391aea287811e289", "wrap": "b6873a86bc86ee45"}


@pytest.mark.parametrize("border", ds.BORDERS)
def test_level_consistency_9_17_33(border):
    maps = {n: bake(n, seed=21, border=border, columns=3, rows=2, roughness=0.6) for n in (9, 17, 33)}
    for small, big in ((9, 17), (17, 33), (9, 33)):
        step = (big - 1) // (small - 1)
        even = ds.patch_view(maps[big], big)[:, ::step, :, ::step].reshape(maps[small].shape)
        assert np.array_equal(even, maps[small]), (small, big)
        assert np.array_equal(ds.coarsen(maps[big], big, small), maps[small])
    assert not np.array_equal(maps[17][:9, :9], maps[9][:9, :9])  # not trivially equal


def _level_residuals(h, n, level, border):
    """Value minus the mean of its four neighbours for every point of ``level`` (float64)."""
    s = (n - 1) >> (level - 1)
    half = s // 2
    g = ds.patch_view(h.astype(np.float64), n)
    centre = g[:, half::s, :, half::s]
    diamond = centre - (g[:, 0:n - 1:s, :, 0:n - 1:s] + g[:, 0:n - 1:s, :, s::s]
                        + g[:, s::s, :, 0:n - 1:s] + g[:, s::s, :, s::s]) / 4
    assert border == "zero"
    a = g[:, s:n - 1:s, :, half::s] - (g[:, s:n - 1:s, :, 0:n - 1:s] + g[:, s:n - 1:s, :, s::s]
                                       + centre[:, :-1] + centre[:, 1:]) / 4
    b = g[:, half::s, :, s:n - 1:s] - (centre[..., :-1] + centre[..., 1:]
                                       + g[:, 0:n - 1:s, :, s:n - 1:s] + g[:, s::s, :, s:n - 1:s]) / 4
    return np.concatenate([diamond.ravel(), a.ravel(), b.ravel()])


def test_per_level_variance_follows_the_amplitudes():
    """Each level's random term (value − mean of its neighbours) has variance amplitude².
    64×64 patches of 33²: level 1 has 4096 samples (standard error of the variance ratio
    √(2/4096) ≈ 2.2 %), finer levels more; tolerance 10 % (≥ 4.5 standard errors)."""
    amplitudes = (2.0, 0.5, 1.0, 0.25, 0.125)  # not monotone: the variance must follow the list
    n = 33
    h = bake(n, seed=99, columns=64, rows=64, amplitudes=amplitudes)
    for level, amplitude in enumerate(amplitudes, start=1):
        residual = _level_residuals(h, n, level, "zero")
        ratio = residual.var() / amplitude**2
        assert abs(ratio - 1) < 0.10, (level, ratio)
        assert abs(residual.mean()) < 0.1 * amplitude


def _stream_position(n, level, block, i, j, border="zero"):
    """Index into the random stream of point (i, j) of a block of one level (one patch)."""
    counts = ds.level_draw_counts(n, 1, 1, border)
    position = sum(sum(c) for c in counts[:level - 1])
    k = 2 ** (level - 1)
    inner = k if border == "wrap" else k - 1
    width = {"diamond": k, "a": k, "b": inner}[block]
    position += sum(counts[level - 1][:("diamond", "a", "b").index(block)])
    return position + i * width + j


def test_formula_4_2_holds():
    """Thesis Formula 4.2 at the stage-3 square point x = (3, 4) of a 9×9 patch:
    x = (a + b + c + d + 6s + 6t)/16 + (rnd_p + rnd_q)/4 + rnd_x, with p = (3, 3), q = (3, 5)
    the stage-2 (level-3 diamond) points beside it, s = (2, 4), t = (4, 4) above and below,
    a, b the outer corners of p and c, d those of q; rnd = amplitude · the stream's value."""
    amplitudes = (1.0, 0.7, 0.4)
    seed = 5
    h = bake(9, seed=seed, amplitudes=amplitudes).astype(np.float64)
    z = np.random.default_rng(seed).standard_normal(ds.draw_count(9), dtype=np.float32).astype(np.float64)
    rnd_p = amplitudes[2] * z[_stream_position(9, 3, "diamond", 1, 1)]  # centre (3, 3)
    rnd_q = amplitudes[2] * z[_stream_position(9, 3, "diamond", 1, 2)]  # centre (3, 5)
    rnd_x = amplitudes[2] * z[_stream_position(9, 3, "b", 1, 1)]        # (3, 4): centre row 1, column 2·1 + 2
    a, b, c, d = h[2, 2], h[4, 2], h[2, 6], h[4, 6]
    s, t = h[2, 4], h[4, 4]
    x = (a + b + c + d + 6 * s + 6 * t) / 16 + (rnd_p + rnd_q) / 4 + rnd_x
    assert h[3, 4] == pytest.approx(x, abs=2e-6)
    assert h[3, 3] == pytest.approx((a + b + s + t) / 4 + rnd_p, abs=1e-6)


@pytest.mark.parametrize("border", ds.BORDERS)
@pytest.mark.parametrize("n", [3, 5, 9, 17, 33])
def test_loop_oracle_agrees_exactly(n, border):
    amplitudes = ds.level_amplitudes(n.bit_length() - 1, roughness=0.55)
    fast = ds.diamond_square(n, np.random.default_rng(40 + n), columns=3, rows=2, border=border,
                             amplitudes=amplitudes)
    slow = diamond_square_loops(n, 40 + n, columns=3, rows=2, border=border, amplitudes=amplitudes)
    assert fast.tobytes() == slow.tobytes()


def test_draw_count_is_one_value_per_computed_point():
    for n in (3, 9, 257):
        assert ds.draw_count(n, 3, 2, "zero") == 6 * (n - 2) ** 2
        assert ds.draw_count(n, 3, 2, "wrap") == 6 * ((n - 1) ** 2 - 1)


def test_memory_peak_at_most_three_times_the_output():
    n = 1025
    tracemalloc.start()
    try:
        heights = bake(n)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= 3 * heights.nbytes, peak / heights.nbytes
    assert peak >= heights.nbytes  # the trace sees numpy's buffers


def test_progress_rises_to_one():
    seen = []
    bake(65, progress=seen.append)
    assert len(seen) == 12 and seen == sorted(seen) and seen[-1] == 1.0  # 6 levels, 2 steps each
    assert seen[-2] == pytest.approx(1 - 2 * 32 * 31 / 63**2)  # before the last square step


def test_extreme_but_valid_input_stays_finite():
    one, other = bake(17, seed=1, roughness=0.0), bake(17, seed=2, roughness=0.0)
    # only level 1 draws: every texel is the centre's value times the same interpolation weight
    assert np.allclose(one / one[8, 8], other / other[8, 8], atol=1e-6) and np.count_nonzero(one) == 15 * 15
    assert np.all(bake(9, amplitudes=(0, 0, 0)) == 0)
    rough = bake(9, amplitudes=(1e12, 1e12, 1e12), columns=2, rows=2)
    assert np.isfinite(rough).all() and np.abs(rough).max() > 1e11
    assert np.isfinite(bake(257, roughness=8.0)).all()
    big = ds.level_amplitudes(13, roughness=8.0)  # 8^12 ≈ 6.9e10: allowed
    assert max(big) < ds.MAX_AMPLITUDE


@pytest.mark.parametrize("size, nearest", [(30, "17 or 33"), (2, "3"), (8194, "8193"), (100, "65 or 129"),
                                           (1, "3"), (16, "9 or 17")])
def test_bad_size_names_nearest_valid_sizes(size, nearest):
    with pytest.raises(ValueError, match=rf"size={size}: must be 2\^m \+ 1 .* nearest valid sizes are {nearest}$"):
        ds.check_size(size)


@pytest.mark.parametrize("size", [9.5, "abc", None, True])
def test_size_must_be_an_integer(size):
    with pytest.raises(ValueError, match="size=.*must be an integer"):
        ds.check_size(size)


@pytest.mark.parametrize("options, message", [
    ({"roughness": -0.1}, r"roughness=-0.1: must be a finite number ≥ 0"),
    ({"roughness": float("nan")}, r"roughness=nan: must be a finite number ≥ 0"),
    ({"roughness": float("inf")}, r"roughness=inf"),
    ({"amplitudes": (1, -1, 1)}, r"amplitudes=-1: must be a finite number ≥ 0"),
    ({"amplitudes": (1, float("nan"), 1)}, r"amplitudes=nan"),
    ({"amplitudes": (1, 0.5)}, r"2 values, but the patch has 3 levels"),
    ({"roughness": 1e7}, r"reach 1e\+14; allowed is at most 1e\+12"),
    ({"roughness": 1e100}, r"^roughness=1e\+100: the amplitudes reach 1e\+200; allowed is at most 1e\+12"),
    ({"roughness": 1.7e308}, r"^roughness=1.7e\+308: the amplitudes reach 2.89e\+616; allowed"),
])
def test_bad_amplitudes_are_refused(options, message):
    with pytest.raises(ValueError, match=message):
        ds.level_amplitudes(3, **options)


@pytest.mark.parametrize("roughness, levels, reach", [
    (1e26, 13, r"1e\+312"),  # r^12 overflows a float: refused by its logarithm
    (1e100, 13, r"1e\+1200"),
    (10.5, 13, r"1.8e\+12"),  # just above the limit: the exact check
])
def test_huge_roughness_is_refused_without_overflow(roughness, levels, reach):
    expected = rf"^roughness={re.escape(repr(roughness))}: the amplitudes reach {reach}; allowed is at most"
    with pytest.raises(ValueError, match=expected):
        ds.level_amplitudes(levels, roughness=roughness)
    assert max(ds.level_amplitudes(levels, roughness=10.0)) == 1e12  # the limit itself is allowed


def test_bad_arguments_of_the_core():
    with pytest.raises(ValueError, match="border='mirror': allowed are zero, wrap"):
        bake(9, border="mirror")
    with pytest.raises(ValueError, match="rng=7: must be a numpy.random.Generator"):
        ds.diamond_square(9, 7)
    with pytest.raises(ValueError, match="columns=0: must be an integer ≥ 1"):
        bake(9, columns=0)


@pytest.mark.parametrize("text, expected", [("8x8", (8, 8)), ("3X2", (3, 2)), ("4×1", (4, 1)), ((2, 5), (2, 5))])
def test_count_parsing(text, expected):
    assert pm.parse_count(text) == expected


@pytest.mark.parametrize("text, message", [("0x1", "count below 1x1"), ("1x0", "count below 1x1"),
                                           ("8", "must be COLUMNSxROWS"), ("axb", "must be COLUMNSxROWS"),
                                           ("2x2x2", "must be COLUMNSxROWS"), ("-1x4", "count below 1x1")])
def test_bad_count_is_refused(text, message):
    with pytest.raises(ValueError, match=f"--count={text!r}: .*{message}"):
        pm.parse_count(text)


def test_output_above_2_gib_needs_force():
    with pytest.raises(ValueError, match=r"--count=3x3 with --size=8193: the output needs 2.25 GiB.*--force"):
        pm.make_layout(size=8193, count="3x3")
    layout = pm.make_layout(size=8193, count="3x3", force=True)  # checked only, nothing baked
    assert (layout.width, layout.height) == (3 * 8193, 3 * 8193)
    with pytest.raises(ValueError, match="GiB"):  # normals count: 4 channels of 8193² × 2×2
        pm.make_layout(size=8193, count="2x2", normals=True)
    assert pm.make_layout(size=8193, count="2x2").count == 4


def test_amplitudes_per_pass_of_a_multi_level_bake():
    """Thesis passes: 9×9 (levels 1–3), 17×17 (level 4), 33×33 (level 5); explicit amplitudes
    take precedence over a roughness."""
    layout = pm.make_layout(size=33, roughness=0.55, amplitudes="1,0.5,0.25", levels="9,17,33")
    assert layout.amplitudes == (1.0, 1.0, 1.0, 0.5, 0.25) and layout.roughness is None
    assert pm.make_layout(size=33, amplitudes="1,0.5,0.25", levels="17,9").amplitudes == (1, 1, 1, 0.5, 0.25)
    assert pm.pass_amplitudes((2.0, 1.0), (5, 33)) == (2.0, 2.0, 1.0, 1.0, 1.0)
    per_level = pm.make_layout(size=9, amplitudes="3,2,1", levels="3,5,9")  # one pass per level: the same
    assert per_level.amplitudes == (3, 2, 1)


def test_local_patch_coordinates_hit_the_texel_centres_of_patch_k():
    layout = pm.make_layout(size=9, count="3x2", seed=4)
    heights = pm.bake(layout)
    i, j = np.meshgrid(np.arange(9), np.arange(9), indexing="ij")  # i: column in the patch, j: row from the bottom
    for k in range(layout.count):
        u, v = layout.local_to_uv(k, i / 8, j / 8)
        column, row = u * layout.width - 0.5, (1 - v) * layout.height - 0.5  # texel-centre indices (row 0 on top)
        assert np.allclose(column, np.rint(column), atol=1e-9) and np.allclose(row, np.rint(row), atol=1e-9)
        picked = heights[np.rint(row).astype(int), np.rint(column).astype(int)]
        assert np.array_equal(picked, ds.patch(heights, 9, k, 3)[::-1].T[i, j])  # patch rows flipped: v up


def test_layout_addresses_patches_and_round_trips_through_the_header():
    layout = pm.make_layout(size=33, count="4x2", seed=2**40 + 3, roughness=0.1 + 0.2, levels="9,17")
    assert layout.levels == (9, 17, 33)
    assert layout.patch_pixels(5) == (33, 33)
    assert layout.patch_uv(0) == (0.0, 0.5, 0.25, 1.0)  # patch 0 is at the top left: v from 0.5 to 1
    assert pm.Layout.from_header(layout.header()) == layout
    assert layout.at_size(9).amplitudes == layout.amplitudes[:3]
    with pytest.raises(ValueError, match=r"k=8: the patchmap holds patches 0 … 7"):
        layout.patch_pixels(8)


@pytest.mark.parametrize("options, message", [
    ({"seed": -1}, r"--seed=-1: must be an integer from 0 to"),
    ({"seed": 1.5}, r"--seed=1.5"),
    ({"roughness": -0.5, "amplitudes": "1,1,1,1,1"}, r"--roughness=-0.5: must be a finite number ≥ 0"),
    ({"amplitudes": "1,0.5", "levels": "9,17,33"}, r"give 5 \(one per level\) or, with --levels 9,17,33, 3"),
    ({"amplitudes": "1,x"}, r"--amplitudes='1,x': must be numbers separated by commas"),
    ({"amplitudes": "1,0.5,0.25"}, r"3 values, but --size 33 has 5 levels"),
    ({"amplitudes": "1,1,-2,1,1"}, r"-2.0 is not allowed"),
    ({"roughness": -1}, r"--roughness=-1: must be a finite number ≥ 0"),
    ({"levels": "9,20"}, r"--levels='9,20': size=20: must be 2\^m \+ 1 .* 17 or 33"),
    ({"levels": "9,65"}, r"65 is larger than --size 33"),
    ({"border": "tile"}, r"--border='tile': allowed are zero, wrap"),
])
def test_bad_layout_input_is_refused(options, message):
    with pytest.raises(ValueError, match=message):
        pm.make_layout(size=33, **options)


def test_bench_rows_have_the_metrics_of_the_issue():
    from bumpkit.addon.bench import dspatch

    rows = list(dspatch.rows(True, cases=((17, 2, 2), (33, 1, 1)), oracle_sizes=(33,)))
    assert [(r["variant"], r["params"]["size"]) for r in rows] == [("vectorised", 17), ("vectorised", 33),
                                                                  ("loop-oracle", 33)]
    for r in rows:
        assert r["backend"] == "numpy" and r["seconds"] > 0
        assert r["metrics"]["ratio_to_randn"] == pytest.approx(r["metrics"]["bake_seconds"]
                                                               / r["metrics"]["randn_seconds"])
    for r in rows[:2]:
        assert {"bake_seconds", "write_seconds", "peak_mb", "ratio_to_randn"} <= set(r["metrics"])
        assert r["metrics"]["peak_mb"] >= r["metrics"]["output_mb"] > 0  # the bound itself: see the 1025² test
    assert rows[2]["metrics"]["vectorised_speedup"] > 1
    assert rows[2]["metrics"]["pairs"] == dspatch.ORACLE_PAIRS >= 3  # a median of interleaved rounds


def test_interleaved_timing_runs_the_functions_in_turn():
    from bumpkit.addon.bench import dspatch

    calls = []
    times, results = dspatch.interleaved((lambda: calls.append("a") or 1, lambda: calls.append("b") or 2), 3)
    assert calls == ["a", "b"] * 4  # one warm-up round, then three timed rounds
    assert [len(t) for t in times] == [3, 3] and all(t >= 0 for t in times[0] + times[1])
    assert results == [1, 2]
