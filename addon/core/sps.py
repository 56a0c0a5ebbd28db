# SPDX-License-Identifier: GPL-3.0-or-later
"""SubPixelSurface (SPS), numpy reference (thesis §4.5, Listings 8-11, Formula 4.3).

Per shading point a small height patch imitates the micro-surface inside one pixel; each of
its points gets a normal, and the lighting of all normals is combined. The node group
(``node_groups/sps``) and the OSL script (``osl/sps.osl``) compute the same numbers, in
the same order of float32 operations, so golden tests can compare them pixel by pixel.

Conventions (shared by the three backends):

- ``uv`` is (..., 2) float32 texture coordinates, V up. Tangent space: X along +U, Y along +V,
  Z the surface normal. The thesis flips Y at the end of Listing 6 because Direct3D's v runs
  down; with Blender's v up no flip is needed.
- The *brush frame* at a point is an angle φ (as cos φ, sin φ) and brush coordinates
  (along, across) in units of the texture repeat; the seed of Listing 8 is
  ``(along · stretch, across)``.
- A patch has 3 × 3 heights ``h[j, i]`` (row j, column i). Rows are biased as in Listing 8:
  rows 0 and 2 lie in [0.5, 1], row 1 in [0, 0.5], so the micro-surface forms a groove
  along the brush (the along axis). Indices wrap: the patch is one period of a tileable
  micro-surface, so every point has four neighbours.
- Samples come in columns of three: N = 3 is the middle column (the SPS-EM restriction of
  Listing 10), N = 9 the whole patch (Listing 9); larger N (12 … 24 in the node group, 1080 and 8640
  for the converged references) add independent patch copies. Copies keep the statistics of
  the micro-surface, so every N estimates the same material; a larger single patch with
  Listing 8's alternating rows would not (its interior rows see symmetric neighbours).

The random function ``rnd`` of Listing 8 is a permutation-polynomial hash on the integer
cell ``floor(seed · c_e)``: ``p(x) = ((34 x + 1) x) mod 289`` applied three times
(to the cell's x, then with its y added, then with a salt added). Every intermediate value is
an integer below 2^24, so float32 arithmetic (Math nodes, GLSL, OSL, numpy) computes it
exactly; an error of ±289 in a modulo is harmless because ``p(x + 289) = p(x) mod 289``.
Only a seed within rounding of a cell border can hash differently between backends.

That hash is too weak to make patch copies: with x = a + 17 b, p(x) = a + 17 (b + 2a²) mod
289, so a further round ``p(h + copy)`` is a fixed function of copy 0's value whose high digit
follows copy 0's, and copies come out correlated. Copies 1, 2, … hash the cell afresh with
cube rounds ``x ↦ x³ mod 1019`` (a permutation, as 3 does not divide 1018; the rounds of the
MiMC construction, Albrecht et al. 2016), keyed by the copy and the salt: every product stays
below 4·1019² < 2^22, so it is exact in float32 and a floored modulo of it is exact too, and
the copies are independent draws (correlation between copies ≈ 0, tested).
"""

from dataclasses import replace

import numpy as np

from .params import Param

# Every public parameter: unit, default, range (the node group, the sidebar, the OSL metadata and the
# README read these; ``osl`` names the script's parameter).
PARAMS = {
    "Repeat": Param("Repeat", 200.0, 1.0, 1e5, "cells/UV", "hash cells per UV unit (texture repeat)"),
    "Stretch": Param("Stretch", 0.05, 0.0, 100.0, "×", "factor on the along-brush seed; small = long strokes"),
    "Strength": Param("Strength", 1.0, 0.0, 1000.0, "slope/texel", "height scale of the specular patch"),
    "Diffuse Ratio": Param("Diffuse Ratio", 1.25, 0.0, 10.0, "×", "diffuse patch strength / specular (thesis 10/8)"),
    "Anisotropy": Param("Anisotropy", 1.0, 0.0, 1.0, "", "blend from the plain normal (0) to full SPS (1)"),
    "Angle": Param("Angle", 0.0, -1e6, 1e6, "°", "brush direction from +U towards +V (wrapped to 0..360)"),
    "Twist": Param("Twist", 90.0, -1e6, 1e6, "°/UV", "LINEAR: turn of the direction per UV unit of U"),
    "Centre": Param("Centre", (0.5, 0.5, 0.0), -1e6, 1e6, "UV", "RADIAL/LINEAR: centre (u, v)", "NodeSocketVector"),
    "Direction": Param("Direction", (1.0, 0.0, 0.0), -1e6, 1e6, "UV", "INPUT: brush direction (u, v), any length",
                       "NodeSocketVector"),
    "Mask": Param("Mask", 1.0, 0.0, 1.0, "", "steering: multiplies the anisotropy"),
    "Sine Frequency": Param("Sine Frequency", 2.0, 0.0, 1e4, "periods/UV", "Listing 11 sine frequency"),
    "Sine Amplitude": Param("Sine Amplitude", 0.5, 0.0, 10.0, "", "Listing 11 amplitude (v' = 2v − 1 units)"),
    "Sine Width": Param("Sine Width", 0.3, 0.0, 10.0, "", "Listing 11 band width (v' units)"),
    "Sine Speed": Param("Sine Speed", 0.25, -1e4, 1e4, "UV/s", "Listing 11 speed along U"),
    "Time": Param("Time", 0.0, -1e9, 1e9, "s", "animation time (driven by frame / fps)"),
    "Color": Param("Color", (0.8, 0.8, 0.8), 0.0, 1.0, "linear RGB", "base colour", "NodeSocketColor"),
    "Roughness": Param("Roughness", 0.25, 0.0, 1.0, "", "GGX roughness of every glossy lobe"),
    "Metallic": Param("Metallic", 1.0, 0.0, 1.0, "", "0 dielectric, 1 metal"),
    "Specular": Param("Specular", 0.5, 0.0, 1.0, "", "dielectric glossy weight"),
    "Light Direction": Param("Light Direction", (0.0, 0.0, 1.0), -1e6, 1e6, "world", "classic: towards the light",
                             "NodeSocketVector"),
    "Ambient": Param("Ambient", 0.05, 0.0, 1.0, "", "classic: ambient factor"),
    "Phong Intensity": Param("Phong Intensity", 1.0, 0.0, 100.0, "", "classic: Phong weight"),
    "Shininess": Param("Shininess", 64.0, 1.0, 1e4, "", "classic: Phong exponent"),
    "Environment Factor": Param("Environment Factor", 0.0, 0.0, 1.0, "", "classic EM: lerp(env, 1, f) (Listing 10)"),
}
_OSL_NAMES = {"Direction": "DirectionVector"}
_NOT_IN_OSL = ("Light Direction", "Ambient", "Phong Intensity", "Shininess", "Environment Factor")
PARAMS = {name: param if name in _NOT_IN_OSL else replace(param, osl=_OSL_NAMES.get(name, name.replace(" ", "")))
          for name, param in PARAMS.items()}

F32 = np.float32
HASH_PRIME = 289.0
HASH_SCALE = F32(1.0 / 288.0)  # hash value 0..288 → [0, 1]
COPY_PRIME = 1019.0  # modulus of the copies' cube rounds (prime, 3 ∤ 1018)
COPY_SCALE = F32(1.0 / 1018.0)  # copy hash value 0..1018 → [0, 1]
DIFFUSE_SALT = 101.0  # salt offset of a separate diffuse patch

# Listing 8's multipliers of the seed, entry e = j·n + i of the 3 × 3 patch (h[i][j] there).
LISTING8_MULTIPLIERS = (7.21, 9.33, 11.19, 2.98, 1.0, 4.38, 3.57, 1.72, 9.61)
MAX_STRENGTH = 1000.0  # largest Strength (the shaders clamp linked inputs to 0..this)
MAX_COPIES = 1019  # copies 0 … 1018 differ (the copy index enters the cube rounds mod 1019)
MAX_SAMPLES = MAX_COPIES * 9

LINEAR_MIN_TWIST = 1e-3  # rad/UV: below it LINEAR strokes are straight (the stream function's 1/k)
LINEAR_MIN_COS = 1e-3  # |cos φ| clamp of the LINEAR stream function (strokes along V)
RADIAL_MIN_RADIUS = 1e-12  # r clamp of the RADIAL stream function's logarithm

DIRECTION_MODES = ("GLOBAL", "LINEAR", "RADIAL", "INPUT", "RANDOM")


def multiplier(i, j):
    """Listing 8's seed multiplier of patch entry (column ``i``, row ``j``), float32."""
    return F32(LISTING8_MULTIPLIERS[j * 3 + i])


def permute(x):
    """``((34 x + 1) x) mod 289`` for float32 integers 0 ≤ x < 702 (exact in float32)."""
    x = np.asarray(x, F32)
    return np.mod((x * F32(34.0) + F32(1.0)) * x, F32(HASH_PRIME)).astype(F32)


def cube_round(x):
    """``x³ mod 1019`` for float32 integers 0 ≤ x < 2·1019 (exact in float32)."""
    x = np.asarray(x, F32)
    p = F32(COPY_PRIME)
    return np.mod(np.mod(x * x, p) * x, p).astype(F32)


def reduce_copy(x):
    """Float32 integer ``x`` (|x| < 2^24) → ``x mod 1019``; twice, as a shader's floored
    modulo of a large x may be off by ±1019, and the second one, of a small value, is exact."""
    p = F32(COPY_PRIME)
    return np.mod(np.mod(np.asarray(x, F32), p), p).astype(F32)


def copy_key(copy, salt):
    """The first two cube rounds of a copy's hash, ``(copy³ mod 1019) + salt`` cubed: one
    number per (copy, salt), float32 (the node group passes it to its hash as a constant)."""
    return cube_round(cube_round(reduce_copy(copy)) + F32(salt))


def hash_cell(ix, iy, salt, copy=0):
    """Hash of integer cell (ix, iy) (float32 arrays of integers) and ``salt`` (0..288) → [0, 1].

    Copy 0 (every N ≤ 9): the three ``p`` rounds, values multiples of 1/288. Copy 1 … 1018
    (the further patches of large N): cube rounds keyed by the copy, then the salt, then the
    cell's x and y, values multiples of 1/1018, independent of other copies. Float32.
    """
    ix, iy = np.asarray(ix, F32), np.asarray(iy, F32)
    if copy:
        c = cube_round(cube_round(copy_key(copy, salt) + reduce_copy(ix)) + reduce_copy(iy))
        return (c * COPY_SCALE).astype(F32)
    a = permute(np.mod(ix, F32(HASH_PRIME)))
    b = permute(a + np.mod(iy, F32(HASH_PRIME)))
    c = permute(b + F32(salt))
    return (c * HASH_SCALE).astype(F32)


def rnd(seed, c, salt, copy=0):
    """Listing 8's ``rnd(seed · c)``: hash of the cell ``floor(seed · c)``; seed (..., 2) float32."""
    seed = np.asarray(seed, F32)
    cell = np.floor(seed * F32(c))
    return hash_cell(cell[..., 0], cell[..., 1], salt, copy)


def height_patch(seed, *, salt=0.0, copy=0):
    """The biased 3 × 3 height patch of Listing 8 at ``seed`` (..., 2) → (..., 3, 3) float32.

    ``h[..., j, i]``: rows 0 and 2 in [0.5, 1], row 1 in [0, 0.5] (Listing 8's rows [0, 1],
    [-1, 0], [0, 1] scaled back with ``h·0.5 + 0.5``), so the patch is a groove along the
    brush. Entry (i, j) hashes ``floor(seed · c_ij)`` with salt ``j·3 + i + salt``. The
    intensity factor of Listing 8 is applied later, as the strength of the normals.
    """
    seed = np.asarray(seed, F32)
    rows = []
    for j in range(3):
        sign = F32(-1.0) if j == 1 else F32(1.0)
        row = [(rnd(seed, multiplier(i, j), (j * 3 + i + salt) % HASH_PRIME, copy) * sign)
               * F32(0.5) + F32(0.5) for i in range(3)]
        rows.append(np.stack(row, -1))
    return np.stack(rows, -2).astype(F32)


def four_neighbour_normal(h, hr, hl, ha, hb, strength):
    """Listing 6's 4-neighbour normal, in closed form, float32 (tangent space, unit length).

    Listing 6 scales the neighbour height differences ``d = (h_neighbour - h)·strength``,
    normalises the four vectors r = (1, 0, d_r), l = (-1, 0, d_l), a = (0, 1, d_a),
    b = (0, -1, d_b) and normalises ``r×a − l×a − r×b + l×b``. With ``i_x = 1/√(1 + d_x²)``
    that sum is ``((i_a + i_b)(d_l i_l − d_r i_r), (i_r + i_l)(d_b i_b − d_a i_a),
    (i_r + i_l)(i_a + i_b))``, which is what all three backends compute. Returns (..., 3).
    """
    s = F32(strength)
    dr, dl = (hr - h) * s, (hl - h) * s
    da, db = (ha - h) * s, (hb - h) * s

    def inv_len(d):
        with np.errstate(over="ignore"):
            return (F32(1.0) / np.sqrt(d * d + F32(1.0))).astype(F32)

    ir, il, ia, ib = inv_len(dr), inv_len(dl), inv_len(da), inv_len(db)
    sx, sy = ia + ib, ir + il
    n = np.stack([sx * (dl * il - dr * ir), sy * (db * ib - da * ia), sy * sx], -1).astype(F32)
    return normalize(n)


def normalize(v):
    """v / |v| in float32 (zero stays zero); v (..., 3)."""
    v = np.asarray(v, F32)
    length = np.sqrt(np.sum(v * v, -1, keepdims=True, dtype=F32)).astype(F32)
    return np.where(length > 0, v / np.where(length > 0, length, F32(1.0)), v).astype(F32)


def check_samples(samples):
    """``samples`` must be a multiple of 3 from 3 to MAX_SAMPLES; returns it as an int."""
    if not isinstance(samples, (int, np.integer)) or samples < 3 or samples % 3 or samples > MAX_SAMPLES:
        raise ValueError(f"samples={samples!r}: allowed are multiples of 3 from 3 to {MAX_SAMPLES}")
    return int(samples)


def check_strength(strength):
    """``strength`` must be a number from 0 to MAX_STRENGTH (as the Strength parameter); float32."""
    value = float(strength)
    if not 0.0 <= value <= MAX_STRENGTH:  # also refuses NaN
        raise ValueError(f"Strength={strength!r}: allowed is 0 to {MAX_STRENGTH:g} slope/texel")
    return F32(value)


def sample_entries(samples, first_copy=0):
    """(copy p, column i, row j) of each sample, in sample order.

    Samples come in columns of 3 (rows j = 0, 1, 2); column c is column ``(1 + c) mod 3`` of
    patch copy ``first_copy + c // 3``. So N = 3 is the middle column of one patch (Listing
    10), N = 9 the whole patch (Listing 9), and larger N add independent patches of the same
    statistics; ``first_copy`` splits a large N into passes (as the OSL script's FirstCopy).
    """
    samples = check_samples(samples)
    if not isinstance(first_copy, (int, np.integer)) or not 0 <= first_copy <= MAX_COPIES - samples / 9:
        raise ValueError(f"first_copy={first_copy!r}: allowed are 0 to {MAX_COPIES} − samples/9")
    return [(first_copy + c // 3, (1 + c) % 3, j) for c in range(samples // 3) for j in range(3)]


def patch_normals(h, strength, entries):
    """Normals of the patch ``h`` (..., 3, 3) at ``entries`` [(i, j), ...] → (..., N, 3).

    Indices wrap (the patch is one period of a tileable micro-surface).
    """
    out = []
    for i, j in entries:
        c = h[..., j, i]
        hr, hl = h[..., j, (i + 1) % 3], h[..., j, (i - 1) % 3]
        ha, hb = h[..., (j + 1) % 3, i], h[..., (j - 1) % 3, i]
        out.append(four_neighbour_normal(c, hr, hl, ha, hb, strength))
    return np.stack(out, -2)


def rotate_z(normals, cos_phi, sin_phi):
    """Formula 4.3: rotate (..., N, 3) normals about Z by φ given as cos φ, sin φ (...)."""
    c, s = np.asarray(cos_phi, F32)[..., None], np.asarray(sin_phi, F32)[..., None]
    x, y, z = normals[..., 0], normals[..., 1], normals[..., 2]
    return np.stack([x * c - y * s, x * s + y * c, z], -1).astype(F32)


def brush_frame(uv, *, mode="GLOBAL", angle_deg=0.0, twist_deg=90.0, centre=(0.5, 0.5),
                direction=None, repeat=200.0):
    """(cos φ, sin φ, along, across) at ``uv`` (..., 2); along/across in repeat units, float32.

    - ``GLOBAL``: φ = angle (wrapped to [0°, 360°), so 360° is exactly 0°).
    - ``LINEAR``: φ = angle + twist·(u − centre_u): the direction turns linearly across U.
    - ``RADIAL``: strokes around ``centre`` (counter-clockwise), φ is the circle's tangent
      plus ``angle``: circles at angle 0, logarithmic spirals otherwise, rays at 90°.
    - ``INPUT``: φ from ``direction`` (..., 2), a UV-space vector (any length; zero → +U).
    - ``RANDOM``: φ = 360°·hash(floor(uv·repeat)) per cell (micro-particle paint).

    ``across`` is a stream function of the direction field: its level lines (the strokes,
    whose hash cells are long along them) run along (cos φ, sin φ) everywhere, so the
    streaks turn with the normals. GLOBAL, INPUT, RANDOM: (along, across) = R(−φ)·uv·repeat.
    LINEAR: the strokes solve dv/du = tan φ(u), i.e. v + ln|cos φ|/k = const with
    k = twist in radians per UV unit (|cos φ| clamped at 1e-3; below |k| = 1e-3 the straight
    strokes of φ at the centre); along is the projection on the centre direction. RADIAL:
    across = r^cos α · e^(θ sin α) (α = angle, θ the polar angle, so r at α = 0), constant
    on the spirals; it has a seam on the ray θ = ±π when α is not 0° or 180°; along = θ·r.
    """
    uv = np.asarray(uv, F32)
    u, v = uv[..., 0], uv[..., 1]
    rep = F32(repeat)
    deg = F32(np.pi / 180.0)
    if mode not in DIRECTION_MODES:
        raise ValueError(f"direction mode={mode!r}: allowed are {', '.join(DIRECTION_MODES)}")
    if mode == "RADIAL":
        du, dv = u - F32(centre[0]), v - F32(centre[1])
        r = np.sqrt(du * du + dv * dv).astype(F32)
        safe = np.where(r > F32(1e-12), r, F32(1.0))
        tc = np.where(r > F32(1e-12), -dv / safe, F32(1.0)).astype(F32)
        ts = np.where(r > F32(1e-12), du / safe, F32(0.0)).astype(F32)
        a = np.mod(F32(angle_deg), F32(360.0)) * deg
        ca, sa = F32(np.cos(a)), F32(np.sin(a))
        c, s = tc * ca - ts * sa, ts * ca + tc * sa
        theta = np.arctan2(dv, du).astype(F32)
        spiral = np.exp(np.log(np.maximum(r, F32(RADIAL_MIN_RADIUS))) * ca + theta * sa).astype(F32)
        return c.astype(F32), s.astype(F32), (theta * r) * rep, spiral * rep
    if mode == "GLOBAL":
        phi = np.broadcast_to(np.mod(F32(angle_deg), F32(360.0)) * deg, u.shape)
        c, s = np.cos(phi).astype(F32), np.sin(phi).astype(F32)
    elif mode == "LINEAR":
        phi = np.mod(F32(angle_deg) + F32(twist_deg) * (u - F32(centre[0])), F32(360.0)) * deg
        c, s = np.cos(phi).astype(F32), np.sin(phi).astype(F32)
        phi0 = np.mod(F32(angle_deg), F32(360.0)) * deg
        c0, s0 = F32(np.cos(phi0)), F32(np.sin(phi0))
        k = F32(twist_deg) * deg
        if abs(k) >= F32(LINEAR_MIN_TWIST):
            log_cos = np.log(np.maximum(np.abs(c), F32(LINEAR_MIN_COS))).astype(F32)
            across = (v + log_cos / k) * rep
        else:
            across = (v * c0 - u * s0) * rep
        return c, s, ((u * c0 + v * s0) * rep).astype(F32), across.astype(F32)
    elif mode == "INPUT":
        d = np.broadcast_to(np.asarray((1.0, 0.0) if direction is None else direction, F32), uv.shape)
        length = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]).astype(F32)
        ok = length > F32(1e-12)
        safe = np.where(ok, length, F32(1.0))
        c = np.where(ok, d[..., 0] / safe, F32(1.0)).astype(F32)
        s = np.where(ok, d[..., 1] / safe, F32(0.0)).astype(F32)
    else:  # RANDOM
        cell = np.floor(uv * rep)
        phi = hash_cell(cell[..., 0], cell[..., 1], 288.0) * F32(2.0 * np.pi)
        c, s = np.cos(phi).astype(F32), np.sin(phi).astype(F32)
    pu, pv = u * rep, v * rep
    return c, s, (pu * c + pv * s).astype(F32), (pv * c - pu * s).astype(F32)


def sps_normals(uv, *, samples=9, repeat=200.0, stretch=0.05, strength=1.0, anisotropy=1.0,
                diffuse_ratio=1.25, separate_diffuse=False, mode="GLOBAL", angle_deg=0.0,
                twist_deg=90.0, centre=(0.5, 0.5), direction=None, mask=None, first_copy=0):
    """Tangent-space specular and diffuse normals of the SPS patch at ``uv`` (..., 2).

    ``samples``: N, a multiple of 3 (see :func:`sample_entries`, also for ``first_copy``). ``repeat``: hash cells per
    UV unit; ``stretch``: factor on the along-brush seed coordinate (Listing 9's stroke
    type; small values give long strokes). ``strength``: height scale of the specular patch
    (slope per patch texel for a height step of 1; 0 to MAX_STRENGTH, else ValueError naming
    Strength); the diffuse patch has
    ``strength · diffuse_ratio`` (Listing 9 uses intensities /10 and /8, a ratio of 1.25) and,
    with ``separate_diffuse``, its own hash salt. ``anisotropy`` blends the plain normal (0)
    to the full patch normal (1); ``mask`` (...) in [0, 1] multiplies it (steered SPS).
    Returns (specular (..., N, 3), diffuse (..., N, 3)), float32, unit length.
    """
    entries = sample_entries(samples, first_copy)
    strength = check_strength(strength)
    c, s, along, across = brush_frame(uv, mode=mode, angle_deg=angle_deg, twist_deg=twist_deg,
                                      centre=centre, direction=direction, repeat=repeat)
    seed = np.stack([along * F32(stretch), across], -1).astype(F32)
    blend = np.broadcast_to(F32(anisotropy), c.shape)
    if mask is not None:
        blend = (blend * np.asarray(mask, F32)).astype(F32)
    out = ([], [])
    for copy in sorted({p for p, _, _ in entries}):
        local = [(i, j) for p, i, j in entries if p == copy]
        h = height_patch(seed, copy=copy)
        hd = height_patch(seed, salt=DIFFUSE_SALT, copy=copy) if separate_diffuse else h
        for target, patch, scale in ((out[0], h, F32(strength)),
                                     (out[1], hd, F32(strength) * F32(diffuse_ratio))):
            normals = rotate_z(patch_normals(patch, scale, local), c, s)
            target.append(blend_normals(normals, blend))
    return tuple(np.concatenate(parts, -2) for parts in out)


def blend_normals(normals, blend):
    """normalize(mix((0, 0, 1), n, blend)) for (..., N, 3) normals and blend (...)."""
    b = np.asarray(blend, F32)[..., None, None]
    plain = np.array([0.0, 0.0, 1.0], F32)
    return normalize(plain + (normals - plain) * b)


def to_world(normals, tangent, bitangent, normal):
    """Tangent-space normals (..., N, 3) → world, normalised, with frames (..., 3) each."""
    t, b, nn = (np.asarray(x, F32)[..., None, :] for x in (tangent, bitangent, normal))
    w = normals[..., 0:1] * t + normals[..., 1:2] * b + normals[..., 2:3] * nn
    return normalize(w)


def sine_mask(uv, *, frequency=2.0, amplitude=0.5, width=0.3, speed=0.25, time=0.0):
    """Listing 11's steering mask: 1 where |v' − A·sin(2π f u')| < width/2, else 0 (float32).

    u' = u + time·speed, v' = (v − 0.5)·2; ``time`` in seconds (the add-on drives it from
    the frame), ``speed`` in UV units per second, ``frequency`` in periods per UV unit.
    """
    uv = np.asarray(uv, F32)
    u = uv[..., 0] + F32(time) * F32(speed)
    v = (uv[..., 1] - F32(0.5)) * F32(2.0)
    base = np.sin(u * F32(frequency) * F32(2.0 * np.pi)).astype(F32) * F32(amplitude)
    return (np.abs(v - base) < F32(width) / F32(2.0)).astype(F32)


def slope_spread(normals):
    """RMS slope of tangent-space normals (..., N, 3) along the brush and across it.

    Slopes are −n_x/n_z and −n_y/n_z of the *unrotated* patch; returns (σ_along, σ_across)
    over all samples and points, the input of the fitted-anisotropy Principled comparison.
    """
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    sx, sy = -n[:, 0] / n[:, 2], -n[:, 1] / n[:, 2]
    return float(np.sqrt(np.mean(sx * sx))), float(np.sqrt(np.mean(sy * sy)))


def combine_values(values, combine):
    """§4.5.4's combinations over the sample axis -2 of (..., N, C): scaled, saturated, max.

    ``scaled`` is sum/N, ``saturated`` the sum (clipped at 1 after the ambient is added, see
    :func:`classic_shading`), ``max`` the maximum.
    """
    values = np.asarray(values, F32)
    total = values[..., 0, :]
    for k in range(1, values.shape[-2]):
        total = np.maximum(total, values[..., k, :]) if combine == "max" else total + values[..., k, :]
    if combine == "scaled":
        return (total * F32(1.0 / values.shape[-2])).astype(F32)
    if combine in ("saturated", "max"):
        return total.astype(F32)
    raise ValueError(f"combine={combine!r}: allowed are scaled, saturated, max")


def classic_shading(spec_normals, diff_normals, light, view, *, colour=(0.8, 0.8, 0.8), ambient=0.05,
                    phong=1.0, shininess=64.0, combine="scaled", environment=None, environment_factor=0.0):
    """The thesis' explicit lighting (Listings 9, 10): ambient + Lambert + Phong per normal.

    ``spec_normals``, ``diff_normals`` (..., N, 3) world (Listing 9's two patches); ``light``
    and ``view`` (..., 3) unit vectors from the point towards the light and the viewer.
    D = combine(max(N_d·L, 0)), S = combine(phong·max(R·V, 0)^shininess) with
    R = 2(N_s·L)N_s − L; result = colour·ambient + colour·D + S (``saturated``: clipped at 1).
    With ``environment`` (..., 3), Listing 10: (colour·ambient + colour·D)·lerp(env, 1, f) + S.
    Returns (..., 3) float32.
    """
    colour = np.asarray(colour, F32)
    l, v = np.asarray(light, F32)[..., None, :], np.asarray(view, F32)[..., None, :]
    ndl_s = np.sum(spec_normals * l, -1, dtype=F32)
    refl = spec_normals * (ndl_s * F32(2.0))[..., None] - l
    rdv = np.maximum(np.sum(refl * v, -1, dtype=F32), F32(0.0))
    highlight = F32(phong) * rdv ** F32(shininess)
    lambert = np.maximum(np.sum(diff_normals * l, -1, dtype=F32), F32(0.0))
    d = combine_values(lambert[..., None], combine)
    s = combine_values(highlight[..., None], combine)
    base = colour * F32(ambient) + colour * d
    if environment is not None:
        env = np.asarray(environment, F32)
        f = F32(min(max(environment_factor, 0.0), 1.0))
        base = base * (env + (F32(1.0) - env) * f)
    out = base + s
    return (np.minimum(out, F32(1.0)) if combine == "saturated" else out).astype(F32)
