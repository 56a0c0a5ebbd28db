# SPDX-License-Identifier: GPL-3.0-or-later
"""Ray-primitive intersections: against brute-force inside tests, and the hard cases
(tangent rays, rays parallel to an axis or a face, far origins, the torus quartic). NaN-free."""

import numpy as np
import pytest

from bumpkit.addon.core import intersect as X
from bumpkit.addon.core import patterns as P

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def _inside_sphere(p, r):
    return np.linalg.norm(p, axis=-1) <= r


def _inside_cylinder(p, r, h):
    return (np.hypot(p[..., 0], p[..., 1]) <= r) & (np.abs(p[..., 2]) <= h)


def _inside_cone(p, r0, r1, h):
    rho = r0 + (r1 - r0) * (p[..., 2] + h) / (2 * h)
    return (np.hypot(p[..., 0], p[..., 1]) <= rho) & (np.abs(p[..., 2]) <= h)


def _inside_box(p, half):
    return (np.abs(p) <= half).all(-1)


def _inside_rounded_box(p, half, r):
    q = np.abs(p) - (np.asarray(half) - r)
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0) - r <= 0


def _inside_torus(p, R, r):
    return X.torus_sdf(p.reshape(-1, 3), R, r).reshape(p.shape[:-1]) <= 0


def _random_rays(rng, n, spread=1.2):
    """Rays from a sphere of radius 3 aimed at random points near the origin."""
    start = rng.normal(size=(n, 3))
    start *= 3.0 / np.linalg.norm(start, axis=1, keepdims=True)
    target = rng.uniform(-spread, spread, size=(n, 3))
    return start, target - start  # |d| ≈ 3: t in units of |d|


def _brute_first(inside, o, d, t_max=2.5, steps=8000):
    t = np.linspace(0.0, t_max, steps)
    inn = inside(o[:, None, :] + t[None, :, None] * d[:, None, :])
    first = np.where(inn.any(1), t[np.argmax(inn, 1)], np.inf)
    return first, t[1] - t[0]


CASES = {
    "sphere": (lambda o, d: X.first_hit(*X.sphere(o, d, 0.8)), lambda p: _inside_sphere(p, 0.8)),
    "cylinder": (lambda o, d: X.first_hit(*X.cylinder(o, d, 0.5, 0.7)), lambda p: _inside_cylinder(p, 0.5, 0.7)),
    "cone": (lambda o, d: X.first_hit(*X.capped_cone(o, d, 0.9, 0.2, 0.6)), lambda p: _inside_cone(p, 0.9, 0.2, 0.6)),
    "pointed-cone": (lambda o, d: X.first_hit(*X.capped_cone(o, d, 0.0, 0.7, 0.8)), lambda p: _inside_cone(p, 0.0, 0.7, 0.8)),
    "box": (lambda o, d: X.first_hit(*X.box(o, d, (0.7, 0.4, 0.5))), lambda p: _inside_box(p, (0.7, 0.4, 0.5))),
    "rounded-box": (lambda o, d: X.rounded_box(o, d, (0.7, 0.5, 0.4), 0.2),
                    lambda p: _inside_rounded_box(p, (0.7, 0.5, 0.4), 0.2)),
    "torus": (lambda o, d: X.torus(o, d, 0.7, 0.25), lambda p: _inside_torus(p, 0.7, 0.25)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_first_hit_agrees_with_brute_force(name):
    hit, inside = CASES[name]
    rng = np.random.default_rng(7)
    o, d = _random_rays(rng, 200)
    t, n = hit(o, d)
    assert np.isfinite(n).all() and not np.isnan(t).any()
    brute, dt = _brute_first(inside, o, d)
    # a ray that only touches the body within one step may be found by one method alone
    both = np.isfinite(t) & np.isfinite(brute)
    assert (np.isfinite(t) == np.isfinite(brute)).mean() >= 0.99
    assert np.isfinite(t).sum() > 40  # the sample exercises hits, not just misses
    assert np.abs(t[both] - brute[both]).max() <= 2 * dt
    # normals: unit, outward (against the ray where it enters)
    assert np.allclose(np.linalg.norm(n[np.isfinite(t)], axis=1), 1.0)
    assert (np.einsum("ij,ij->i", n, d)[np.isfinite(t)] <= 1e-9).all()


def test_sphere_far_origin_keeps_precision():
    """A unit sphere seen from 1e7 away: the stable form puts the hit on the surface."""
    o = np.array([[-1e7, 0.3, 0.2]])
    d = np.array([[1.0, 0.0, 0.0]])
    t, n = X.first_hit(*X.sphere(o, d, 1.0))
    p = o + t[:, None] * d
    assert abs(np.linalg.norm(p) - 1.0) < 1e-8
    # the textbook (-b - sqrt(b² - ac)) / a loses most digits here
    b, c = (o * d).sum(), (o * o).sum() - 1.0
    naive = -b - np.sqrt(b * b - c)
    assert abs(np.linalg.norm(o + naive * d) - 1.0) > 1e-3


def test_tangent_rays_touch_a_sphere_without_nan():
    r = 0.5
    o = np.array([[r, 0.0, 5.0], [r * (1 + 1e-9), 0.0, 5.0], [r * (1 - 1e-9), 0.0, 5.0]])
    d = np.array([[0.0, 0.0, -1.0]] * 3)
    t, n = X.first_hit(*X.sphere(o, d, r))
    assert t[0] == pytest.approx(5.0, abs=1e-6) and n[0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)
    assert t[1] == np.inf
    assert np.isfinite(t[2]) and np.isfinite(n).all()


def test_rays_parallel_to_the_cylinder_axis():
    o = np.array([[0.3, 0.0, 5.0], [0.6, 0.0, 5.0], [0.5, 0.0, 5.0], [0.3, 0.0, 0.0]])
    d = np.array([[0.0, 0.0, -1.0]] * 4)
    t_in, t_out, n = X.cylinder(o, d, 0.5, 0.7)
    t, n = X.first_hit(t_in, t_out, n)
    assert t[0] == pytest.approx(5.0 - 0.7) and n[0] == pytest.approx([0, 0, 1])
    assert t[1] == np.inf  # outside the side: never inside
    assert t[2] == pytest.approx(5.0 - 0.7)  # on the side: inside (closed set)
    assert t[3] == 0.0 and n[3] == pytest.approx([0, 0, 1])  # starts inside: cut face
    assert np.isfinite(n).all()
    # same for a cone's axis and a cone's side direction (the linear case of its quadric)
    k = (0.2 - 0.9) / 1.2
    side = np.array([[-k, 0.0, 1.0]]) / np.hypot(k, 1.0)  # parallel to the cone's generatrix
    o2 = np.array([[0.0, 0.0, 5.0], [-0.3 + 2.4 * k / np.hypot(k, 1.0) * np.hypot(k, 1.0), 0.0, -3.0]])
    d2 = np.array([[0.0, 0.0, -1.0], side[0]])
    t2, n2 = X.first_hit(*X.capped_cone(o2, d2, 0.9, 0.2, 0.6))
    assert t2[0] == pytest.approx(5.0 - 0.6) and np.isfinite(n2).all()
    brute, dt = _brute_first(lambda p: _inside_cone(p, 0.9, 0.2, 0.6), o2[1:], d2[1:], t_max=6.0)
    assert abs(t2[1] - brute[0]) <= 2 * dt


def test_rays_in_a_box_face_and_along_edges():
    half = np.array([0.5, 0.5, 0.5])
    o = np.array([[-3.0, 0.0, 0.5], [-3.0, 0.5, 0.5], [-3.0, 0.0, 0.5000001], [-3.0, 0.2, 0.1]])
    d = np.array([[1.0, 0.0, 0.0]] * 4)
    t, n = X.first_hit(*X.box(o, d, half))
    assert t[0] == pytest.approx(2.5) and t[1] == pytest.approx(2.5) and t[2] == np.inf
    assert n[3] == pytest.approx([-1, 0, 0])
    assert np.isfinite(n).all()


def test_torus_quartic_precision_and_grazing_rays():
    R, r = 0.7, 0.2
    # from far away along the equator: the hit is the outer equator
    o = np.array([[-1e4, 0.0, 0.0], [-5.0, 0.0, r], [-5.0, 0.0, r * (1 + 1e-6)], [0.0, 0.0, 5.0]])
    d = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    t, n = X.torus(o, d, R, r)
    assert t[0] == pytest.approx(1e4 - (R + r), abs=1e-9)
    assert n[0] == pytest.approx([-1.0, 0.0, 0.0], abs=1e-9)
    # tangent to the top of the tube: a double root at x = -R
    assert t[1] == pytest.approx(5.0 - R, abs=1e-3) and n[1] == pytest.approx([0, 0, 1], abs=2e-3)
    assert t[2] == np.inf  # just above: a miss, not a spurious root
    assert t[3] == np.inf  # down the hole
    # without moving the origin, the same quartic from far away loses the root
    coeff = X.torus_quartic(o[:1], d[:1], R, r)
    s = X.quartic_roots(coeff).real.min()
    assert abs(s - t[0]) > 1e-6
    # random rays: every hit is on the surface, to float64 precision
    rng = np.random.default_rng(3)
    o3, d3 = _random_rays(rng, 2000)
    t3, n3 = X.torus(o3, d3, R, r)
    hit = np.isfinite(t3)
    p = o3[hit] + t3[hit, None] * d3[hit]
    assert np.abs(X.torus_sdf(p, R, r)).max() < 1e-7
    assert np.isfinite(n3).all()


def test_torus_rays_skimming_along_the_tube():
    """Rays 84° from the axis that start on the top of a thin tube and run along it (as in the
    OSL grazing test), so close that sphere tracing needs hundreds of steps. The first hit is
    on the surface, no sampled point before it is inside, and any miss never enters."""
    R, r = 0.4, 0.02
    rng = np.random.default_rng(11)
    theta = np.radians(84.0)
    d = np.tile([-np.sin(theta), 0.0, -np.cos(theta)], (400, 1))
    o = np.column_stack([0.129 + rng.uniform(-0.003, 0.003, 400), -0.375 + rng.uniform(-0.003, 0.003, 400),
                         np.full(400, r)])  # torus frame: the surface is the plane of the tube's top
    t, n = X.torus(o, d, R, r)
    hit = np.isfinite(t)
    assert hit.mean() > 0.5 and np.isfinite(n).all()
    p = o[hit] + t[hit, None] * d[hit]
    assert np.abs(X.torus_sdf(p, R, r)).max() < 1e-7 * (R + r)
    s = np.linspace(0.0, 1.0, 4001)[:-1]
    for i in np.flatnonzero(hit)[:80]:
        assert (X.torus_sdf(o[i] + (s * t[i])[:, None] * d[i], R, r) > -1e-9).all()
    # sphere tracing (steps of the distance, at least 1e-3 r) needs more than 256 steps for many
    march, steps = np.zeros(len(o)), np.zeros(len(o), int)
    for _ in range(2048):
        dist = X.torus_sdf(o + march[:, None] * d, R, r)
        active = hit & (dist > 1e-6 * (R + r)) & (march < t)
        march = np.where(active, march + np.maximum(dist, 1e-3 * r), march)
        steps += active
    assert (steps > 256).sum() >= 10  # 22 of 400
    for i in np.flatnonzero(~hit)[:60]:
        along = o[i] + np.linspace(0.0, 3.0, 30001)[:, None] * d[i]
        assert (X.torus_sdf(along, R, r) > -1e-9).all()


def test_stable_quadratic_has_no_cancellation():
    # t² - 2·1e8 t + 1 = 0: roots 1e8 ± √(1e16 - 1); the small one is 5e-9
    t0, t1, real = X.stable_quadratic(1.0, -1e8, 1.0)
    assert real and t0 == pytest.approx(5e-9, rel=1e-12) and t1 == pytest.approx(2e8, rel=1e-12)
    t0, t1, real = X.stable_quadratic(0.0, 2.0, -4.0)  # linear: 4t - 4 = 0
    assert real and t0 == t1 == 1.0
    assert not X.stable_quadratic(1.0, 0.0, 1.0)[2]


def test_patterns_stay_finite_at_grazing_views():
    """View vectors from 0° to exactly 90° (z = 0) and below: every output finite."""
    uv = np.random.default_rng(1).uniform(0, 1, (400, 2))
    for name in ("rivets", "rounded_tiles", "chain_mail", "knurling"):
        pattern = P.load(name)
        for view in ([0, 0, 1], [1, 0, 1e-9], [1, 0.3, 0.0], [0.2, 1.0, -0.1]):
            out = P.evaluate(pattern, uv, view, light=(1.0, 0.0, 1e-9))
            for key, value in out.items():
                assert np.isfinite(value).all(), (name, view, key)
            assert (out["depth"] <= pattern["depth"] + 1e-9).all()
