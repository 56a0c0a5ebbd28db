# SPDX-License-Identifier: GPL-3.0-or-later
"""DiamondSquare height fields ("DSPatches", thesis §2.5.2 and §4.4), vectorised with numpy.

numpy reference, no ``bpy``. Heights are float32, as a shader reads them.

Grid
----
A patch is an ``n × n`` grid, ``n = 2^m + 1`` (3 ≤ n ≤ 8193), refined in ``m`` *levels*. Level
``l`` (1 … m) has the coarse spacing ``s = (n − 1) / 2^(l−1)`` and the half spacing ``h = s / 2``;
it first sets the square centres (the *diamond* step: rows and columns ``h, h+s, …``), then the
edge midpoints (the *square* step: ``(i·s, h + j·s)`` and ``(h + i·s, j·s)``). Every new value is

    mean of its four neighbours + amplitude[l] · z,      z ~ N(0, 1) (float32)

with the neighbours at distance ``h``: the diagonal corners for a diamond point, left, right,
up and down for a square point (summed in that order, then multiplied by 0.25, in float32).
The corners of a patch start at 0.

Border modes
------------
``zero`` (the thesis)
    the outer ring of every patch is exactly 0 and is never computed. Every computed point is
    then an interior point, and all four neighbours of an interior point exist, so the square
    step never averages fewer than four values (there is no partial average in this mode).
``wrap`` (seamless tiling, for whole heightmaps)
    indices are taken modulo ``n − 1``: the square step at the first row and column reaches
    across to the last diamond row/column, and the last row and column are copies of the first.
    The tiled image (period ``n − 1``) has no seam.

Patchmaps
---------
``columns × rows`` patches lie side by side in one (rows·n, columns·n) array; row 0 is the top
(as EXR stores it). Patch ``k`` is column ``k % columns``, row ``k // columns`` from the top.
All patches are refined together, level by level, on strided views of that one array.

Random stream (part of the determinism contract)
------------------------------------------------
One draw ``rng.standard_normal(N, dtype=float32)`` with one value per computed point, laid out
level-major: level 1, level 2, … m. Within a level: the diamond points, then the square points
on the coarse rows ``(i·s, h + j·s)`` ("A"), then those on the coarse columns ``(h + i·s, j·s)``
("B"). Each block is in row-major image order over the whole patchmap, i.e. a C-order array of
shape (rows, i, columns, j). Per level and patch the blocks hold k², k(k−1), (k−1)k values in
``zero`` mode and k², k², k² in ``wrap`` mode, with k = 2^(l−1); so N = rows·columns·(n−2)²
(zero) or rows·columns·((n−1)² − 1) (wrap). Because the counts of level l depend on l alone,
the first levels of a bigger patch use the same numbers as a smaller patch of the same seed and
count: the (2^(m−1)+1)-patch equals the (2^m+1)-patch at its even indices (level consistency),
which makes the 9×9, 17×17 and 33×33 maps refinements of one another, as the thesis'
multi-pass is. The same seed gives bit-identical output for a given numpy version (PCG64 with
numpy's float32 ziggurat normals; numpy may change a distribution's algorithm in a feature
release, so bakes record the numpy version).

Amplitudes
----------
Either ``roughness`` r (amplitude of level l = r^(l−1), level 1 has 1) or an explicit list with
one amplitude per level. The thesis' 9×9 first pass covers levels 1–3: its stage 1 fills the
even texels with scaled random values in one go (collapsing the first levels so a shader can
reach them), where Bumpkit runs levels 1 and 2 as ordinary DiamondSquare levels; its stages 2
and 3 are the diamond and square steps of level 3. Each further pass adds one level, so the
per-pass ``intensity`` factors are the amplitudes of those levels (pass 1 → levels 1–3, pass p
→ level p + 2). The thesis draws ``intensity · (2·rnd − 1)`` (uniform); Bumpkit draws normal
values, so the random term of level l has variance amplitude[l]². Formula 4.2 (the height of a
stage-3 square point written through the stage-2 values) holds here term by term.
"""

import math

import numpy as np

BORDERS = ("zero", "wrap")
MIN_SIZE, MAX_SIZE = 3, 8193
DEFAULT_ROUGHNESS = 0.55
MAX_AMPLITUDE = 1e12  # keeps every height finite in float32 (|h| ≲ Σ amplitudes · 6)
VALID_SIZES = tuple(2**m + 1 for m in range(1, 14))


def nearest_sizes(size):
    """The valid sizes just below and above ``size`` (one of them may be missing at the ends)."""
    below = [n for n in VALID_SIZES if n < size]
    above = [n for n in VALID_SIZES if n > size]
    return tuple(x for x in (below[-1] if below else None, above[0] if above else None) if x is not None)


def check_size(size, param="size"):
    """``size`` as an int if it is 2^m + 1 in 3 … 8193; ``ValueError`` naming the nearest sizes."""
    if isinstance(size, str) and size.strip().lstrip("-").isdigit():
        size = int(size)
    try:
        value = int(size)
        ok = value == float(size)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or isinstance(size, bool):
        raise ValueError(f"{param}={size!r}: must be an integer 2^m + 1 from {MIN_SIZE} to {MAX_SIZE}")
    if value not in VALID_SIZES:
        near = " or ".join(str(n) for n in nearest_sizes(value))
        raise ValueError(f"{param}={size!r}: must be 2^m + 1 from {MIN_SIZE} to {MAX_SIZE}; "
                         f"the nearest valid sizes are {near}")
    return value


def level_count(size):
    """Number of refinement levels m of an n = 2^m + 1 patch."""
    return check_size(size).bit_length() - 1


def check_border(border, param="border"):
    if border not in BORDERS:
        raise ValueError(f"{param}={border!r}: allowed are {', '.join(BORDERS)}")
    return border


def _check_amplitude(value, param):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{param}={value!r}: must be a number ≥ 0") from None
    if not math.isfinite(number) or number < 0:
        raise ValueError(f"{param}={value!r}: must be a finite number ≥ 0")
    return number


def _check_roughness_peak(r, levels, roughness):
    """Refuse a roughness whose top amplitude r^(levels−1) is above :data:`MAX_AMPLITUDE`.

    Compared in log space, so that a huge roughness (e.g. 1e100) is refused by its message
    instead of overflowing while the amplitudes are computed. Within a factor 10 of the limit
    the exact check of :func:`level_amplitudes` decides (the powers are finite there).
    """
    if levels < 2 or r <= 1:
        return
    exponent = (levels - 1) * math.log10(r)
    if exponent <= math.log10(MAX_AMPLITUDE) + 1:
        return
    whole = math.floor(exponent)
    peak = f"{10 ** (exponent - whole):.3g}e+{whole:02d}"
    raise ValueError(f"roughness={roughness!r}: the amplitudes reach {peak}; allowed is at most "
                     f"{MAX_AMPLITUDE:g} per level so that heights stay finite in float32")


def level_amplitudes(levels, *, roughness=DEFAULT_ROUGHNESS, amplitudes=None):
    """Amplitudes of levels 1 … ``levels`` (a tuple of float): explicit, or ``roughness^(l−1)``.

    Refuses a negative or non-finite roughness or amplitude, a list whose length is not
    ``levels``, and amplitudes above :data:`MAX_AMPLITUDE`.
    """
    if amplitudes is not None:
        values = tuple(_check_amplitude(a, "amplitudes") for a in amplitudes)
        if len(values) != levels:
            raise ValueError(f"amplitudes={','.join(f'{a:g}' for a in values)!r}: {len(values)} values, but the "
                             f"patch has {levels} levels (size 2^{levels}+1 = {2**levels + 1}); give one per level")
    else:
        r = _check_amplitude(roughness, "roughness")
        _check_roughness_peak(r, levels, roughness)
        values = tuple(r ** l for l in range(levels))
    peak = max(values, default=0.0)
    if peak > MAX_AMPLITUDE:
        what = "amplitudes" if amplitudes is not None else f"roughness={roughness!r}: the amplitudes"
        raise ValueError(f"{what} reach {peak:.3g}; allowed is at most {MAX_AMPLITUDE:g} per level "
                         "so that heights stay finite in float32")
    return values


def level_draw_counts(size, columns=1, rows=1, border="zero"):
    """Per level, the numbers of draws of the (diamond, square A, square B) blocks."""
    m = level_count(size)
    counts = []
    for level in range(1, m + 1):
        k = 2 ** (level - 1)
        inner = k if border == "wrap" else k - 1
        patches = columns * rows
        counts.append((patches * k * k, patches * inner * k, patches * k * inner))
    return counts


def draw_count(size, columns=1, rows=1, border="zero"):
    """Length N of the one random draw a bake makes (see the module docstring)."""
    return sum(sum(c) for c in level_draw_counts(size, columns, rows, border))


def patch_view(heights, size):
    """A (rows, n, columns, n) view of a patchmap (rows·n, columns·n); patch (r, c) is [r, :, c, :]."""
    height, width = heights.shape
    return heights.reshape(height // size, size, width // size, size)


def patch(heights, size, k, columns):
    """Patch ``k`` (n, n) of a patchmap: column ``k % columns``, row ``k // columns`` from the top."""
    r, c = divmod(k, columns)
    return heights[r * size:(r + 1) * size, c * size:(c + 1) * size]


def coarsen(heights, size, new_size):
    """The patchmap of ``new_size`` (a valid size ≤ ``size``) contained in one of ``size``.

    By level consistency this is exactly the bake of ``new_size`` with the same seed, count and
    amplitudes (the first levels); it takes every 2^j-th texel of each patch. Returns a copy.
    """
    step = (size - 1) // (new_size - 1)
    return np.ascontiguousarray(
        patch_view(heights, size)[:, ::step, :, ::step].reshape(heights.shape[0] // size * new_size, -1))


def check_patch_rows(patch_rows, rows):
    """``(first, stop)``: patch rows first … stop − 1 of a patchmap of ``rows`` patch rows."""
    try:
        first, stop = (int(v) for v in patch_rows)
        ok = 0 <= first < stop <= rows
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"patch_rows={patch_rows!r}: must be (first, stop) with 0 ≤ first < stop ≤ {rows}")
    return first, stop


def stream_runs(rng, runs, chunk=2**22):
    """The values at ``runs`` (ascending, disjoint ``(start, end)`` positions) of the stream
    ``rng.standard_normal(dtype=float32)``, concatenated: float32 (Σ end − start,).

    Normal draws take a variable number of raw random numbers, so the stream cannot be skipped
    ahead: it is drawn in chunks of ``chunk`` values and what lies between the runs is dropped
    (drawing stops at the last run's end).
    """
    out = np.empty(sum(end - start for start, end in runs), np.float32)
    scratch = np.empty(min(chunk, max((start for start, _ in runs), default=0)) or 1, np.float32)
    position = filled = 0
    for start, end in runs:
        while position < start:  # draws of other parts: made, then dropped
            step = min(chunk, start - position)
            rng.standard_normal(dtype=np.float32, out=scratch[:step])
            position += step
        while position < end:
            step = min(chunk, end - position)
            rng.standard_normal(dtype=np.float32, out=out[filled:filled + step])
            filled += step
            position += step
    return out


def band_draws(rng, counts, rows, first, stop, chunk=2**22):
    """The draws of patch rows ``first`` … ``stop`` − 1 out of the stream of a whole patchmap.

    ``counts`` are the whole map's :func:`level_draw_counts`. Every block of the stream is in
    image order with the patch row outermost, so a band's share of a block is one contiguous
    run; the runs in stream order are the stream of a ``stop − first`` row patchmap.
    """
    runs = []
    offset = 0
    for block in (c for level in counts for c in level):
        per_row = block // rows
        runs.append((offset + first * per_row, offset + stop * per_row))
        offset += block
    return stream_runs(rng, runs, chunk)


def diamond_square(size, rng, *, columns=1, rows=1, border="zero", roughness=DEFAULT_ROUGHNESS,
                   amplitudes=None, progress=None, patch_rows=None):
    """DiamondSquare patchmap: ``columns × rows`` patches of ``size × size`` side by side.

    ``rng`` is a ``numpy.random.Generator``; ``border`` is ``"zero"`` or ``"wrap"``; amplitudes
    per level come from ``roughness`` or the explicit list ``amplitudes`` (see the module
    docstring). ``progress(fraction)``, if given, is called after the diamond and the square step
    of each level (0 < fraction ≤ 1, the share of the points done).
    Returns a float32 array (rows·size, columns·size), row 0 at the top. The work is in place:
    besides the output, one float32 buffer of the random draws is allocated.

    ``patch_rows=(first, stop)`` bakes only those patch rows of the patchmap, bit for bit as
    they are in the whole bake (patches are independent once their draws are known; see
    :func:`band_draws`): the result is (stop − first)·size rows high.
    """
    size = check_size(size)
    border = check_border(border)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng={rng!r}: must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed))")
    for name, value in (("columns", columns), ("rows", rows)):
        if int(value) != value or value < 1:
            raise ValueError(f"{name}={value!r}: must be an integer ≥ 1")
    columns, rows = int(columns), int(rows)
    m = size.bit_length() - 1
    amps = level_amplitudes(m, roughness=roughness, amplitudes=amplitudes)
    if patch_rows is None:
        draws = rng.standard_normal(draw_count(size, columns, rows, border), dtype=np.float32)
    else:
        first, stop = check_patch_rows(patch_rows, rows)
        draws = band_draws(rng, level_draw_counts(size, columns, rows, border), rows, first, stop)
        rows = stop - first
    return _refine(size, columns, rows, border, amps, draws, progress)


def _refine(size, columns, rows, border, amps, draws, progress=None):
    """All levels of a patchmap from its draws (in stream order); see :func:`diamond_square`."""
    m = size.bit_length() - 1
    counts = level_draw_counts(size, columns, rows, border)
    total = len(draws)
    heights = np.zeros((rows * size, columns * size), np.float32)
    grid = patch_view(heights, size)
    n = size
    position = 0

    def noise(count, shape, amplitude):
        nonlocal position
        block = draws[position:position + count].reshape(shape)
        position += count
        block *= np.float32(amplitude)
        return block

    for level in range(1, m + 1):
        s = (n - 1) >> (level - 1)
        h = s // 2
        amp = amps[level - 1]
        n_d, n_a, n_b = counts[level - 1]
        # Diamond step: square centres from their four diagonal corners.
        centre = grid[:, h::s, :, h::s]
        np.add(grid[:, 0:n - 1:s, :, 0:n - 1:s], grid[:, 0:n - 1:s, :, s::s], out=centre)
        centre += grid[:, s::s, :, 0:n - 1:s]
        centre += grid[:, s::s, :, s::s]
        centre *= np.float32(0.25)
        centre += noise(n_d, centre.shape, amp)
        if progress is not None:
            progress(position / total)
        if border == "zero":
            _square_zero(grid, n, s, h, noise, n_a, n_b, amp)
        else:
            _square_wrap(grid, n, s, h, noise, n_a, n_b, amp)
        if progress is not None:
            progress(position / total)
    return heights


def _square_zero(grid, n, s, h, noise, n_a, n_b, amp):
    """Square step of the interior edge midpoints (the border ring stays 0)."""
    quarter = np.float32(0.25)
    centres = grid[:, h::s, :, h::s]
    # A: on the coarse rows s … n−1−s, between coarse columns.
    a = grid[:, s:n - 1:s, :, h::s]
    np.add(grid[:, s:n - 1:s, :, 0:n - 1:s], grid[:, s:n - 1:s, :, s::s], out=a)
    a += centres[:, :-1]
    a += centres[:, 1:]
    a *= quarter
    a += noise(n_a, a.shape, amp)
    # B: on the coarse columns s … n−1−s, between coarse rows.
    b = grid[:, h::s, :, s:n - 1:s]
    np.add(centres[..., :-1], centres[..., 1:], out=b)
    b += grid[:, 0:n - 1:s, :, s:n - 1:s]
    b += grid[:, s::s, :, s:n - 1:s]
    b *= quarter
    b += noise(n_b, b.shape, amp)


def _square_wrap(grid, n, s, h, noise, n_a, n_b, amp):
    """Square step with indices modulo n − 1; the last row and column copy the first."""
    quarter = np.float32(0.25)
    centres = grid[:, h::s, :, h::s]
    # A: coarse rows 0 … n−1−s; "up" of row 0 is the last centre row.
    a = grid[:, 0:n - 1:s, :, h::s]
    np.add(grid[:, 0:n - 1:s, :, 0:n - 1:s], grid[:, 0:n - 1:s, :, s::s], out=a)
    a[:, 1:] += centres[:, :-1]
    a[:, 0] += centres[:, -1]
    a += centres
    a *= quarter
    a += noise(n_a, a.shape, amp)
    grid[:, n - 1, :, h::s] = grid[:, 0, :, h::s]
    # B: coarse columns 0 … n−1−s; "left" of column 0 is the last centre column.
    b = grid[:, h::s, :, 0:n - 1:s]
    np.add(centres[..., :-1], centres[..., 1:], out=b[..., 1:])
    np.add(centres[..., -1], centres[..., 0], out=b[..., 0])
    b += grid[:, 0:n - 1:s, :, 0:n - 1:s]
    b += grid[:, s::s, :, 0:n - 1:s]
    b *= quarter
    b += noise(n_b, b.shape, amp)
    grid[:, h::s, :, n - 1] = grid[:, h::s, :, 0]


def band_runs(counts, rows, columns, patch_row, level_rows):
    """Stream positions of one patch row's draws: ``level_rows(level, s)`` gives, per level, the
    ranges ``(i0, i1)`` of block rows (diamond, A, B) wanted, or None for all of them."""
    runs = []
    offset = 0
    for level, blocks in enumerate(counts, 1):
        k = 2 ** (level - 1)
        wanted = level_rows(level)
        for index, (block, block_rows) in enumerate(zip(blocks, (k, k - 1, k))):
            per_row = block // rows  # draws of one patch row in this block
            first, stop = (0, block_rows) if wanted is None else wanted[index]
            per_block_row = per_row // block_rows if block_rows else 0
            start = offset + patch_row * per_row
            runs.append((start + first * per_block_row, start + stop * per_block_row))
            offset += block
    return [run for run in runs if run[1] > run[0]]


def diamond_square_band(size, rng, *, columns=1, rows=1, amplitudes, patch_row, cells, band):
    """Texel rows of one patch row of a ``zero``-border patchmap, bit for bit as the whole bake.

    The patch side is cut into ``cells`` coarse cells (a power of two, 2 ≤ cells ≤ (size − 1)/2)
    of g = (size − 1)/cells texels; ``band = (c0, c1)`` bakes the texel rows c0·g … c1·g − 1 of
    patch row ``patch_row`` (and the last row, size − 1, when c1 = cells). Levels 1 … log2(cells)
    are the (cells + 1)-patch bake of that patch row (level consistency); the finer levels are
    refined in a window of one coarse cell more on each side. A value near a window edge that
    is not the patch border lacks a neighbour and comes out wrong, but each finer level moves
    that error inward by at most its spacing s, g/2 + g/4 + … + 2 < g in all, so the band
    itself is exact. Returns float32 (rows of the band, columns·size); only the band's window
    is allocated, and the stream is drawn as far as the band's last draw.
    """
    n = check_size(size)
    m = level_count(n)
    coarse_levels = int(cells).bit_length() - 1
    if cells != 2 ** coarse_levels or not 2 <= cells <= (n - 1) // 2:
        raise ValueError(f"cells={cells!r}: must be a power of two from 2 to {(n - 1) // 2} (size {n})")
    c0, c1 = band
    if not 0 <= c0 < c1 <= cells:
        raise ValueError(f"band={band!r}: must be (c0, c1) with 0 ≤ c0 < c1 ≤ {cells}")
    amps = level_amplitudes(m, amplitudes=amplitudes)
    g = (n - 1) // cells
    top, bottom = max(0, (c0 - 1) * g), min(n - 1, (c1 + 1) * g)  # the window, rows top … bottom
    wn = bottom - top + 1

    def level_rows(level):
        if level <= coarse_levels:
            return None
        s = (n - 1) >> (level - 1)
        first, last = top // s, bottom // s  # coarse rows of the window at this level
        k = 2 ** (level - 1)
        return ((first, last), (max(0, first - 1), min(k - 1, last)), (first, last))

    counts = level_draw_counts(n, columns, rows, "zero")
    draws = stream_runs(rng, band_runs(counts, rows, columns, patch_row, level_rows))
    coarse_size = cells + 1
    coarse_count = draw_count(coarse_size, columns, 1, "zero")
    coarse = _refine(coarse_size, columns, 1, "zero", amps[:coarse_levels], draws[:coarse_count])
    window = np.zeros((wn, columns, n), np.float32)
    window[::g, :, ::g] = coarse.reshape(coarse_size, columns, coarse_size)[top // g:bottom // g + 1]
    position = coarse_count
    quarter = np.float32(0.25)

    def noise(shape, amplitude):
        nonlocal position
        count = int(np.prod(shape))
        block = draws[position:position + count].reshape(shape)
        position += count
        block *= np.float32(amplitude)
        return block

    for level in range(coarse_levels + 1, m + 1):
        s = (n - 1) >> (level - 1)
        h = s // 2
        amp = amps[level - 1]
        # Diamond step, in the order of diamond_square.
        centre = window[h::s, :, h::s]
        np.add(window[0:wn - 1:s, :, 0:n - 1:s], window[0:wn - 1:s, :, s::s], out=centre)
        centre += window[s::s, :, 0:n - 1:s]
        centre += window[s::s, :, s::s]
        centre *= quarter
        centre += noise(centre.shape, amp)
        # Square step A, on coarse rows that are not the patch border; at a window edge one
        # centre is missing (that value is wrong, and outside the band).
        rows_total = (wn - 1) // s  # centre rows in the window
        ja = 1 if top == 0 else 0
        jb = rows_total - 1 if bottom == n - 1 else rows_total
        a = window[ja * s:jb * s + 1:s, :, h::s]
        np.add(window[ja * s:jb * s + 1:s, :, 0:n - 1:s], window[ja * s:jb * s + 1:s, :, s::s], out=a)
        up = max(0, 1 - ja)
        a[up:] += centre[up + ja - 1:jb]
        down = min(jb, rows_total - 1) - ja + 1
        a[:down] += centre[ja:ja + down]
        a *= quarter
        a += noise(a.shape, amp)
        # Square step B, on the centre rows, between the coarse columns.
        b = window[h::s, :, s:n - 1:s]
        np.add(centre[..., :-1], centre[..., 1:], out=b)
        b += window[0:wn - 1:s, :, s:n - 1:s]
        b += window[s::s, :, s:n - 1:s]
        b *= quarter
        b += noise(b.shape, amp)
    stop = c1 * g + (1 if c1 == cells else 0)
    return np.ascontiguousarray(window[c0 * g - top:stop - top].reshape(stop - c0 * g, columns * n))

