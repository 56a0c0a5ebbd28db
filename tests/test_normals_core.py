# SPDX-License-Identifier: GPL-3.0-or-later
"""The numpy reference of the height-field normals (no rendering)."""

import re

import numpy as np
import pytest

from bumpkit.addon.core import normals

pytestmark = pytest.mark.numpy  # no Blender file: see conftest

ALL = normals.SCHEMES


def linear_field(rows, cols, gx, gy, texel=(1.0, 1.0)):
    """h = gx·x + gy·y with x to the right and y up (towards row 0), x, y in texel-size units."""
    r, c = np.mgrid[0:rows, 0:cols].astype(np.float64)
    return gx * c * texel[0] + gy * (rows - 1 - r) * texel[1]


@pytest.mark.parametrize("scheme", ALL)
@pytest.mark.parametrize("texel", [(1.0, 1.0), (0.5, 2.0), (1 / 64, 1 / 32)])
def test_a_linear_field_gives_its_exact_normal(scheme, texel):
    h = linear_field(12, 9, 0.3, -0.2, texel)
    n = normals.normal_map(h, scheme=scheme, strength=1.5, texel_size=texel)
    expected = normals.normal_from_gradient(0.3, -0.2, 1.5)
    assert n.shape == (12, 9, 3) and n.dtype == np.float32
    inner = normals.angle_deg(n[1:-1, 1:-1], expected)
    assert inner.max() < 1e-3
    assert expected[0] < 0 and expected[1] > 0  # rising to the right tilts -X; falling upwards tilts +Y


def test_up_is_towards_row_zero():
    h = np.zeros((5, 5))
    h[0] = 1.0  # the top row is high: the surface falls towards +Y's opposite
    n = normals.normal_map(h, scheme="central", strength=1.0)
    assert n[1, 2, 1] < -0.1 and abs(n[1, 2, 0]) < 1e-7


def listing6_literal(h, scale):
    """Listing 6 as written (texture v grows downwards, i.e. with the row; Y inverted at the end)."""
    def get(r, c):
        return h[np.clip(r, 0, h.shape[0] - 1), np.clip(c, 0, h.shape[1] - 1)]

    out = np.zeros(h.shape + (3,))
    for row in range(h.shape[0]):
        for col in range(h.shape[1]):
            c = get(row, col)
            vec = lambda dx, dy: np.array([dx, dy, (get(row + dy, col + dx) - c) * scale])  # noqa: E731
            r, l, a, b = (v / np.linalg.norm(v) for v in (vec(1, 0), vec(-1, 0), vec(0, 1), vec(0, -1)))
            n = np.cross(r, a) - np.cross(l, a) - np.cross(r, b) + np.cross(l, b)
            out[row, col] = n / np.linalg.norm(n) * np.array([1, -1, 1])
    return out


def test_scheme_4_is_listing_6():
    rng = np.random.default_rng(7)
    h = rng.random((9, 11))
    n = normals.normal_map(h, scheme=4, strength=3.0)
    assert normals.angle_deg(n, listing6_literal(h, 3.0)).max() < 1e-3


def test_wrap_reads_the_opposite_edge():
    rng = np.random.default_rng(3)
    h = rng.random((8, 10))
    tiled = np.tile(h, (3, 3))
    for scheme in ALL:
        wrapped = normals.normal_map(h, scheme=scheme, wrap=True)
        middle = normals.normal_map(tiled, scheme=scheme)[8:16, 10:20]
        assert normals.angle_deg(wrapped, middle).max() < 1e-4
        clamped = normals.normal_map(h, scheme=scheme)
        assert normals.angle_deg(clamped[0], wrapped[0]).max() > 0.1


def test_normal_at_a_function_matches_the_map_on_texel_centres():
    rng = np.random.default_rng(11)
    h = rng.random((16, 16)).astype(np.float32)

    def sample(uv):  # nearest texel, clamped; row 0 at v = 1
        col = np.clip(np.floor(uv[..., 0] * 16), 0, 15).astype(int)
        row = np.clip(15 - np.floor(uv[..., 1] * 16), 0, 15).astype(int)
        return h[row, col]

    u = (np.arange(16) + 0.5) / 16
    uv = np.stack(np.broadcast_arrays(u[None, :], u[::-1, None]), -1)
    for scheme in ALL:
        at = normals.normal_at(sample, uv, scheme=scheme, texel=(1 / 16, 1 / 16), strength=0.2)
        ref = normals.normal_map(h, scheme=scheme, texel_size=(1 / 16, 1 / 16), strength=0.2)
        assert normals.angle_deg(at, ref).max() < 1e-4


def test_smooth_field_orders_the_schemes():
    """On a smooth field the one-sided 2-scheme is first order, the others second order."""
    size = 64
    x = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(x, x[::-1])
    h = 0.5 + 0.5 * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * v)
    gx = np.pi * np.cos(2 * np.pi * u) * np.cos(2 * np.pi * v)
    gy = -np.pi * np.sin(2 * np.pi * u) * np.sin(2 * np.pi * v)
    truth = normals.normal_from_gradient(gx, gy, 0.1)
    errors = {s: normals.angle_deg(normals.normal_map(h, scheme=s, wrap=True, strength=0.1,
                                                      texel_size=(1 / size, 1 / size)), truth).mean()
              for s in ALL}
    assert errors[2] > 3 * max(errors[s] for s in (4, 8, "central", "sobel"))
    assert all(e < 1.0 for e in errors.values())


@pytest.mark.parametrize("scheme", ALL)
def test_extreme_inputs_give_finite_unit_normals(scheme):
    spike = np.zeros((7, 7))
    spike[3, 3] = 1.0
    cases = [(np.zeros((4, 4)), 1.0, (1, 1)), (np.ones((4, 4)), 1e6, (1e-6, 1e-6)), (np.ones((1, 1)), 1.0, (1, 1))]
    for strength in (0.0, 1e6, -1e6, 1e-30):
        for texel in ((1e-6, 1e-6), (1e6, 1e6), (1e-6, 1e6), (1.0, 1.0)):
            cases.append((spike, strength, texel))
    for h, strength, texel in cases:
        n = normals.normal_map(h, scheme=scheme, strength=strength, texel_size=texel)
        assert np.isfinite(n).all(), (strength, texel)
        assert np.allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5), (strength, texel)
        assert (n[..., 2] >= 0).all()
    flat = normals.normal_map(np.full((4, 4), 0.7), scheme=scheme, strength=1e6)
    assert np.array_equal(flat, np.broadcast_to(np.float32([0, 0, 1]), flat.shape))


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match=r"scheme=3: allowed are 2, 4, 8, central, sobel"):
        normals.normal_map(np.zeros((3, 3)), scheme=3)
    with pytest.raises(ValueError, match=r"strength=inf"):
        normals.normal_map(np.zeros((3, 3)), strength=float("inf"))
    with pytest.raises(ValueError, match=r"texel_size=\(0, 1\)"):
        normals.normal_map(np.zeros((3, 3)), texel_size=(0, 1))
    with pytest.raises(ValueError, match=r"height: must be a 2D array"):
        normals.normal_map(np.zeros((3, 3, 2)))
    with pytest.raises(ValueError, match=r"height: 1 values are NaN"):
        normals.normal_map(np.array([[0.0, np.nan]]))
    assert normals.check_scheme("8") == 8 and normals.check_scheme("Sobel") == "sobel"


def test_angle_of_a_missing_normal_is_nan():
    assert np.isnan(normals.angle_deg(np.zeros(3), np.float32([0, 0, 1])))
    assert normals.angle_deg(np.float32([0, 0, 1]), np.float32([1, 0, 1])) == pytest.approx(45.0)


def test_node_groups_share_the_neighbour_rings_of_the_core():
    from bumpkit.node_groups import normals as node_normals

    assert node_normals._DIRECT_RING is normals.DIRECT_RING and node_normals._DIAGONAL_RING is normals.DIAGONAL_RING
    assert normals.DIRECT_RING == (normals.RIGHT, normals.UP, normals.LEFT, normals.DOWN)
    assert normals.DIRECT_RING == ((1, 0), (0, 1), (-1, 0), (0, -1))  # counter-clockwise from +x


@pytest.mark.parametrize("text, message", [("abc", "--strength='abc': must be a number"),
                                           (None, "--strength=None: must be a number")])
def test_parse_number_names_the_parameter(text, message):
    assert normals.parse_number(" 2.5 ", "--strength") == 2.5
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        normals.parse_number(text, "--strength")
