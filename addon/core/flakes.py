# SPDX-License-Identifier: GPL-3.0-or-later
"""Metallic flakes (glints) of car paint: the numpy reference.

The surface is tiled, in UV space, by the cells of a jittered grid of side ``flake_size``: each
grid cell holds one seed point at a random place in it, and every shading point belongs to the
flake of the nearest seed (a Voronoi tessellation, searched over the 3 × 3 grid cells around
the point, so the flakes are irregular polygons and no grid shows). A flake is present with
probability ``density``; a present flake tilts the normal to a direction drawn from the GGX
(Trowbridge-Reitz) distribution of roughness ``flake_roughness`` around the surface normal,
an absent one leaves the binder's smooth normal.

Random numbers are Blender's White Noise 3D of the cell (the Jenkins lookup3 hash of
``addon/core/brick.py``, which OSL's ``hashnoise`` shares), so the node group, the OSL script
and this reference draw the same flakes:

- the seed point of grid cell (i, j) lies at (i + r, j + g), with (r, g) the first two
  colour channels of White Noise at (i, j, Seed), and the flake is present where the third
  channel b < ``density``;
- its normal comes from White Noise at (i, j, Seed + 0.5): ξ1 = value, ξ2 = green, and blue
  is a per-flake random value (for colour variation). GGX sampling of the normal distribution
  D(m) cos θm: tan θ = α √(ξ1 / (1 − ξ1)), φ = 2π ξ2, with α = roughness² (Principled's map).

Statistics. The area of the footprint covered by a flake does not depend on its normal, so
the footprint's area-weighted distribution of normals is an average of independent GGX draws
(present flakes) and the smooth normal (absent ones): it converges to ``density`` × the GGX
lobe of the flake roughness as the footprint covers more flakes, i.e. as the flakes shrink or
the camera moves away. That is the convergence Kemppinen et al. ("Evaluating and Sampling
Glinty NDFs in Constant Time", SIGGRAPH Asia 2025) design their facets for; Chermain et al.
(I3D 2021, glint anti-aliasing) measure the same error against a converged reference.
The number of flakes whose seed lies in a footprint is a sum of independent Bernoulli draws,
one per grid cell the footprint touches, with probability density × the share of the cell it
covers: a binomial law for a footprint of whole cells and a Poisson-binomial law in general,
with mean density × area — the exact per-footprint count law that Deliot and Belcour (HPG 2023,
"distributed binomial laws") derive for glints on arbitrary footprints. Renderers average a
pixel's samples over its footprint, so no level-of-detail switch is needed for the average;
:func:`footprint_lobe` and :func:`count_law` measure how it converges.

All per-point arithmetic is float32 in the node group's order (the node group and OSL follow
:func:`flake_field` operation by operation).
"""

import numpy as np

from .brick import white_noise3
from .params import Param

F = np.float32
TWO_PI = F(2.0 * np.pi)
XI_MAX = F(0.99999)  # ξ1 → 1 would tilt the flake to 90°: clamp (the hash can round to 1.0)
FAR = F(1e9)  # larger than any squared distance to a seed in the 3 × 3 cells
OFFSETS = tuple((ox, oy) for oy in (-1, 0, 1) for ox in (-1, 0, 1))  # search order of the 3 × 3 cells


def _param(name, default, low, high, keyword, **more):
    return Param(name, default, low, high, keyword=keyword, osl=name.replace(" ", ""), **more)


# The parameters of :func:`flake_field` (its keywords), the group's inputs and the OSL script's.
PARAMS = (
    _param("Flake Size", 0.0008, 1e-6, 1.0, "flake_size", unit="UV units",
           description="mean flake width (the side of the jittered grid's cells)"),
    _param("Density", 0.45, 0.0, 1.0, "density", unit="share of cells",
           description="probability that a cell holds a flake; the rest shows the smooth binder"),
    _param("Flake Roughness", 0.45, 0.0, 1.0, "flake_roughness", unit="Principled roughness",
           description="spread of the flake tilts: their normals follow the GGX lobe of this roughness"),
    _param("Seed", 0, -1000000, 1000000, "seed", socket_type="NodeSocketInt", description="seed of the flakes"),
)
# The car paint around the flakes (the material's, not the flake group's).
PAINT = (
    Param("Base Color", (0.35, 0.01, 0.015), 0.0, 1.0, description="binder colour, linear RGB",
          socket_type="NodeSocketColor"),
    Param("Flake Color", (0.9, 0.88, 0.85), 0.0, 1.0, description="metallic flake colour, linear RGB",
          socket_type="NodeSocketColor"),
    Param("Flake Gloss", 0.3, 0.0, 1.0, unit="Principled roughness",
          description="roughness of each flake's own mirror: small = small, bright glints"),
    Param("Coat", 1.0, 0.0, 1.0, unit="weight", description="clear-coat layer over base and flakes"),
    Param("Coat Roughness", 0.03, 0.0, 1.0, unit="Principled roughness", description="clear-coat roughness"),
)
DEFAULTS = {param.keyword: param.default for param in PARAMS}


def check_params(**params):
    """Refuse unknown or out-of-range parameters with one line naming parameter and range."""
    by_keyword = {param.keyword: param for param in PARAMS}
    for keyword, value in params.items():
        if keyword not in by_keyword:
            raise ValueError(f"{keyword}: unknown; allowed are {', '.join(by_keyword)}")
        by_keyword[keyword].check(value)


# ---------------------------------------------------------------------------------------------
# per point: the flake and its normal

def _cells(u, v, flake_size, seed):
    """Grid coordinates: the cell key (cx, cy, seed) (..., 3) and the position in it (..., 3, z 0)."""
    q = np.stack([np.asarray(u, F) / F(flake_size), np.asarray(v, F) / F(flake_size),
                  np.broadcast_to(F(seed), np.shape(u))], -1)
    cell = np.floor(q)
    return cell, q - cell


def nearest_seed(u, v, *, flake_size, seed=0):
    """The key (cx, cy, seed) (..., 3) of the grid cell whose seed point is nearest to (u, v).

    Seed point of cell c: c + (r, g) of White Noise 3D at (c, Seed); the 3 × 3 cells are
    searched in :data:`OFFSETS` order, a strictly nearer one replacing the best so far.
    """
    cell, local = _cells(u, v, flake_size, seed)
    keep_xy = np.array([1.0, 1.0, 0.0], F)
    best_d2, best_key = None, None
    for ox, oy in OFFSETS:
        key = cell + np.array([ox, oy, 0.0], F)
        _, color = white_noise3(key)
        d = (np.array([ox, oy, 0.0], F) + color * keep_xy) - local
        d2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
        if best_d2 is None:
            best_d2, best_key = d2, key
            continue
        closer = (d2 < best_d2).astype(F)
        best_d2 = d2 * closer + best_d2 * (F(1.0) - closer)
        best_key = key * closer[..., None] + best_key * (F(1.0) - closer)[..., None]
    return best_key


def flake_attributes(key, density):
    """Per flake (cell keys (..., 3)): presence (0/1), ξ1, ξ2 and a random value, each (...)."""
    _, color = white_noise3(key)
    present = (color[..., 2] < F(density)).astype(F)
    xi1, attributes = white_noise3(key + np.array([0.0, 0.0, 0.5], F))
    return present, np.minimum(xi1, XI_MAX), attributes[..., 1], attributes[..., 2]


def ggx_slope_normal(xi1, xi2, present, roughness):
    """Tangent-space normal (..., 3) of a GGX draw (ξ1, ξ2) with α = roughness², tilted only where
    ``present`` is 1: tan θ = α √(ξ1 / (1 − ξ1)), φ = 2π ξ2."""
    alpha = F(roughness) * F(roughness)
    tan_theta = alpha * np.sqrt(xi1 / (F(1.0) - xi1))
    tilt = tan_theta * present
    phi = xi2 * TWO_PI
    m = np.stack([tilt * np.cos(phi), tilt * np.sin(phi), np.ones_like(tilt)], -1)
    return m / np.sqrt(m[..., 0] * m[..., 0] + m[..., 1] * m[..., 1] + m[..., 2] * m[..., 2])[..., None]


def flake_field(u, v, **params):
    """The flakes at float32 UV ``u``, ``v`` (any shape ...).

    Returns ``normal`` (..., 3, tangent space: X along +U, Y along +V, Z the surface normal),
    ``mask`` (1 on a present flake), ``random`` (per-flake 0..1) and ``cell`` (..., 2, the flake's
    grid cell). Parameters: see :data:`PARAMS` (keywords); checked.
    """
    check_params(**params)
    p = {**DEFAULTS, **params}
    u, v = np.broadcast_arrays(np.asarray(u, F), np.asarray(v, F))
    shape = u.shape
    key = nearest_seed(u.reshape(-1), v.reshape(-1), flake_size=p["flake_size"], seed=p["seed"])  # 1-D: the hash's
    present, xi1, xi2, random = flake_attributes(key, p["density"])
    normal = ggx_slope_normal(xi1, xi2, present, p["flake_roughness"])
    return {"normal": normal.reshape(*shape, 3), "mask": present.reshape(shape), "random": random.reshape(shape),
            "cell": key[:, :2].reshape(*shape, 2)}


# ---------------------------------------------------------------------------------------------
# statistics: the smooth lobe, footprint averages, flake counts

def ggx_ndf(cos_theta, alpha):
    """GGX (Trowbridge-Reitz) D(m) for cos θm (any shape), normalised so ∫ D cos θm dω = 1."""
    cos2 = np.asarray(cos_theta, np.float64) ** 2
    a2 = float(alpha) ** 2
    return a2 / (np.pi * (cos2 * (a2 - 1.0) + 1.0) ** 2)


def half_vectors(count=8, max_deg=20.0):
    """``count`` unit half vectors (count, 3) from the normal out to ``max_deg`` along a spiral in φ."""
    theta = np.radians(np.linspace(0.0, max_deg, count))
    phi = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False) * 1.618
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def glint_lobe(normals, halves, gloss_alpha):
    """Each flake's own GGX mirror lobe D_β(h; m) at half vectors ``halves`` (K, 3) for flake
    normals (N, 3): (N, K); the glint a flake of normal m sends along h."""
    cos = np.clip(np.asarray(normals, np.float64) @ np.asarray(halves, np.float64).T, 0.0, 1.0)
    return ggx_ndf(cos, gloss_alpha) * (cos > 0)


def smooth_lobe(halves, *, density, flake_roughness, gloss_alpha, grid=1024):
    """The expected glint lobe (K,) of the flakes at ``halves`` (K, 3): density × E[D_β(h; m)]
    over m drawn from GGX of α = roughness² (the binder between the flakes is a layer of its own).

    Evaluated by the same GGX sampling formula on a stratified ``grid`` × ``grid`` of (ξ1, ξ2):
    a deterministic quadrature whose own error is far below the footprint errors it judges.
    """
    xi = (np.arange(grid) + 0.5) / grid
    xi1, xi2 = np.meshgrid(xi, xi, indexing="ij")
    alpha = flake_roughness ** 2
    tan_theta = alpha * np.sqrt(xi1 / (1.0 - xi1))
    m = np.stack([tan_theta * np.cos(2 * np.pi * xi2), tan_theta * np.sin(2 * np.pi * xi2),
                  np.ones_like(tan_theta)], -1).reshape(-1, 3)
    m /= np.linalg.norm(m, axis=-1, keepdims=True)
    flakes = np.zeros(len(halves))
    for start in range(0, len(m), 1 << 18):
        flakes += glint_lobe(m[start:start + (1 << 18)], halves, gloss_alpha).sum(0)
    return density * flakes / len(m)


def footprint_points(corner, side, samples_per_cell=6):
    """Stratified points (side·s)² × 2 of a square footprint: ``corner`` (u, v) and ``side`` in
    grid cells, ``samples_per_cell`` points per cell side; returned in grid units."""
    count = max(1, int(round(side * samples_per_cell)))
    t = (np.arange(count) + 0.5) / count * side
    gu, gv = np.meshgrid(corner[0] + t, corner[1] + t, indexing="xy")
    return np.stack([gu.ravel(), gv.ravel()], -1)


def footprint_lobe(corner, side, halves, *, density, flake_roughness, gloss_alpha, seed=0, samples_per_cell=6):
    """The flakes' glint lobe (K,) averaged over a square footprint (see :func:`footprint_points`;
    points between flakes add 0): what a pixel of that footprint converges to. Flake size 1, so
    grid units are UV units."""
    points = footprint_points(corner, side, samples_per_cell).astype(F)
    field = flake_field(points[:, 0], points[:, 1], flake_size=1.0, density=density,
                        flake_roughness=flake_roughness, seed=seed)
    return (glint_lobe(field["normal"], halves, gloss_alpha) * field["mask"][:, None]).mean(0)


def relative_error(lobe, reference):
    """RMS over the half vectors of (lobe − reference) / reference: each direction counts alike."""
    return float(np.sqrt(np.mean(((lobe - reference) / reference) ** 2)))


def flake_count(corner, side, *, density, seed=0):
    """The number of present flakes whose seed point lies in the square footprint ``corner`` +
    [0, side)² (grid units): an int for one corner (2,), an int array (N,) for corners (N, 2)."""
    corners = np.asarray(corner, dtype=float)
    first = np.floor(corners).astype(np.int64)[..., None, :]  # (..., 1, 2)
    # the cells first .. first + span - 1 hold every seed point of the footprint; a seed point
    # lies in its own cell, so the cells beyond floor(corner + side) never count
    span = int(np.floor(side)) + 2
    i, j = np.meshgrid(np.arange(span), np.arange(span), indexing="xy")
    cells = first + np.stack([i.ravel(), j.ravel()], -1)  # (..., span², 2)
    key = np.concatenate([cells.astype(F), np.full((*cells.shape[:-1], 1), F(seed))], -1)
    _, color = white_noise3(key)
    points, present = key[..., :2] + color[..., :2], color[..., 2] < F(density)
    low = corners[..., None, :]
    inside = np.all((points >= low) & (points < low + side), axis=-1)
    counts = np.count_nonzero(inside & present, axis=-1)
    return int(counts) if counts.ndim == 0 else counts


def cell_probabilities(corner, side, density):
    """Per grid cell the footprint touches: density × the share of the cell it covers (M,)."""
    def overlaps(start):
        cells = np.arange(np.floor(start), np.floor(start + side) + 1)
        return np.clip(np.minimum(cells + 1, start + side) - np.maximum(cells, start), 0.0, 1.0)

    shares = np.outer(overlaps(corner[1]), overlaps(corner[0])).ravel()
    return density * shares[shares > 0]


def count_law(corner, side, density):
    """The law of :func:`flake_count`: the Poisson-binomial pmf (0..M) of the cell probabilities."""
    pmf = np.array([1.0])
    for p in cell_probabilities(corner, side, density):
        pmf = np.convolve(pmf, [1.0 - p, p])
    return pmf
