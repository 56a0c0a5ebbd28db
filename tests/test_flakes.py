# SPDX-License-Identifier: GPL-3.0-or-later
"""Metallic flakes: the numpy reference's statistics (count law, convergence to the smooth lobe),
the node group (Cycles, EEVEE) and OSL against it, the car-paint generator, bad and extreme input."""

import numpy as np
import pytest

from bumpkit import render
from bumpkit.addon.core import flakes as core
from bumpkit.addon.osl_support import osl_source, script_node
from bumpkit.node_groups import flakes
from scenes import plane_grid

pytestmark = pytest.mark.numpy

F = np.float32
SIDE = 32
# (keywords of flake_field) per plane: defaults at a visible size, dense and rough, sparse and
# smooth with a negative seed, tiny flakes (many per pixel), roughness 0
CASES = (dict(flake_size=0.07), dict(flake_size=0.11, density=1.0, flake_roughness=1.0, seed=7),
         dict(flake_size=0.05, density=0.2, flake_roughness=0.3, seed=-3), dict(flake_size=1e-5, seed=2),
         dict(flake_size=0.09, flake_roughness=0.0))


# ------------------------------------------------------------------------------------------
# the law of the flakes (numpy)

def test_flake_count_follows_its_binomial_law():
    """Footprints of 4 × 4 whole cells: the count is Binomial(16, density); mean and variance within
    4 standard errors of the law's and a chi-square under the 0.1 % quantile."""
    density, side, trials = 0.6, 4, 3000
    rng = np.random.default_rng(1)
    corners = rng.integers(-5000, 5000, size=(trials, 2)).astype(float)
    counts = core.flake_count(corners, side, density=density)
    law = core.count_law((0.0, 0.0), side, density)
    n = side * side
    mean, variance = n * density, n * density * (1 - density)
    assert np.allclose(law @ np.arange(n + 1), mean) and np.allclose(law @ np.arange(n + 1) ** 2 - mean**2, variance)
    assert abs(counts.mean() - mean) < 4 * np.sqrt(variance / trials)
    # the sample variance's standard error for a binomial: sqrt((μ4 - σ⁴(n-3)/(n-1)) / n) ≈ σ² sqrt(2 / n)
    assert abs(counts.var() - variance) < 4 * variance * np.sqrt(2.0 / trials)
    chi2, dof = _chi_square(counts, law, trials)
    assert chi2 < _chi2_quantile_999(dof), (chi2, dof)


def test_flake_count_of_a_shifted_footprint_is_poisson_binomial():
    """A footprint of 2.5 cells at a fractional offset: the Poisson-binomial law of its cells."""
    density, side, trials = 0.4, 2.5, 3000
    rng = np.random.default_rng(2)
    base = rng.integers(-5000, 5000, size=(trials, 2)).astype(float)
    counts = core.flake_count(base + 0.3, side, density=density)
    law = core.count_law((0.3, 0.3), side, density)
    assert np.isclose(law @ np.arange(len(law)), side * side * density)
    chi2, dof = _chi_square(counts, law, trials)
    assert chi2 < _chi2_quantile_999(dof), (chi2, dof)


def _chi_square(counts, law, trials):
    """Pearson's chi-square of ``counts`` against ``law``; bins with expectation < 5 merged into the tails."""
    expected = law * trials
    observed = np.bincount(counts, minlength=len(law))[:len(law)].astype(float)
    keep = expected >= 5
    lo, hi = np.flatnonzero(keep)[[0, -1]]
    e = np.concatenate([[expected[:lo + 1].sum()], expected[lo + 1:hi], [expected[hi:].sum()]])
    o = np.concatenate([[observed[:lo + 1].sum()], observed[lo + 1:hi], [observed[hi:].sum()]])
    return float(((o - e) ** 2 / e).sum()), len(e) - 1


def _chi2_quantile_999(dof):
    """The 99.9 % quantile of chi-square (Wilson-Hilferty), no scipy needed."""
    z = 3.0902
    return dof * (1 - 2 / (9 * dof) + z * np.sqrt(2 / (9 * dof))) ** 3


def test_flake_normals_follow_the_ggx_lobe():
    """Area-weighted tilts of present flakes: the GGX law P(tan θ < t) = t² / (α² + t²)."""
    u, v = np.meshgrid((np.arange(400) + 0.5) / 400, (np.arange(400) + 0.5) / 400)
    field = core.flake_field(u.astype(F), v.astype(F), flake_size=1 / 80, density=0.6, flake_roughness=0.6)
    n = field["normal"][field["mask"] == 1]
    tan = np.hypot(n[:, 0], n[:, 1]) / n[:, 2]
    alpha = 0.36
    for t in (0.1, 0.36, 1.0):
        assert abs(np.mean(tan < t) - t * t / (alpha**2 + t * t)) < 0.03
    assert abs(field["mask"].mean() - 0.6) < 0.03


def test_footprint_lobe_converges_to_the_smooth_lobe():
    """The flakes' glint lobe averaged over a footprint approaches the smooth lobe of the same
    roughness like 1 / side (the flakes under it grow like side²): 12× the side, ≥ 5× less error."""
    halves = core.half_vectors(8)
    options = dict(density=0.45, flake_roughness=0.45, gloss_alpha=0.09, samples_per_cell=3)
    reference = core.smooth_lobe(halves, grid=512, **{k: v for k, v in options.items() if k != "samples_per_cell"})
    rng = np.random.default_rng(3)
    errors = {}
    for side in (2, 24):
        errors[side] = np.median([core.relative_error(core.footprint_lobe(rng.uniform(-1e3, 1e3, 2), side, halves,
                                                                          **options), reference) for _ in range(10)])
    assert errors[24] < 0.2 and errors[2] / errors[24] > 5, errors


def test_extreme_input_stays_finite():
    u, v = core.footprint_points((0.0, 0.0), 1.0, 16).T.astype(F)
    for case in (dict(flake_size=1e-6), dict(flake_size=1.0), dict(density=0.0), dict(density=1.0),
                 dict(flake_roughness=0.0), dict(flake_roughness=1.0), dict(seed=-1000000)):
        field = core.flake_field(u, v, **case)
        assert np.isfinite(field["normal"]).all() and np.allclose(np.linalg.norm(field["normal"], axis=-1), 1, atol=1e-6)
    assert core.flake_field(u, v, density=0.0)["mask"].max() == 0
    assert core.flake_field(u, v, density=1.0)["mask"].min() == 1
    assert np.array_equal(core.flake_field(u, v, flake_roughness=0.0)["normal"][..., 2], np.ones(u.shape, F))


@pytest.mark.parametrize("keywords, message", [
    (dict(density=1.5), "Density=1.5: allowed is 0 to 1 share of cells"),
    (dict(density=-0.1), "Density=-0.1: allowed is 0 to 1 share of cells"),
    (dict(flake_size=0.0), "Flake Size=0.0: allowed is 1e-06 to 1 UV units"),
    (dict(flake_size=-1.0), "Flake Size=-1.0: allowed is 1e-06 to 1 UV units")])
def test_bad_input_names_the_parameter(keywords, message):
    with pytest.raises(ValueError) as error:
        core.flake_field(F(0.5), F(0.5), **keywords)
    assert str(error.value) == message


# ------------------------------------------------------------------------------------------
# the backends against the reference (renders)

def _case_planes(make_node):
    """One plane per case, each with its own material; ``make_node(tree, case)`` → (node, output names)."""
    planes = plane_grid([f"flakes{i}" for i in range(len(CASES))])
    for index, (plane, case) in enumerate(zip(planes, CASES)):
        material, tree, emission = render.emission_material(f"Flakes {index}", obj=plane)
        uv = tree.nodes.new("ShaderNodeTexCoord").outputs["UV"]
        node, names = make_node(tree, uv, case, index)
        combine = tree.nodes.new("ShaderNodeCombineXYZ")
        separate = tree.nodes.new("ShaderNodeSeparateXYZ")
        tree.links.new(node.outputs[names["Tangent Normal"]], separate.inputs[0])
        # emission: (n.x, n.y, mask); n.z = sqrt(1 - x² - y²) as n.z ≥ 0
        tree.links.new(separate.outputs[0], combine.inputs[0])
        tree.links.new(separate.outputs[1], combine.inputs[1])
        tree.links.new(node.outputs[names["Mask"]], combine.inputs[2])
        tree.links.new(combine.outputs[0], emission.inputs["Color"])
        render.aov_output(tree, uv, "uv")
    return (SIDE * len(CASES), SIDE)


def _group_node(tree, uv, case, index):
    group = flakes.ensure(f"Bumpkit Flakes {index}", **case)
    return flakes.node(tree, group, uv=uv), {"Tangent Normal": "Tangent Normal", "Mask": "Mask"}


def _osl_node(tree, uv, case, index):
    node = script_node(tree, osl_source("flakes"), name="flakes")
    tree.links.new(uv, node.inputs["UV"])
    for param in core.PARAMS:
        node.inputs[param.osl].default_value = flakes.checked_values(case)[param.keyword]
    return node, {"Tangent Normal": "TangentNormal", "Mask": "Mask"}


def _check_against_reference(image, uv_image, *, name, tolerance):
    for index, case in enumerate(CASES):
        block = image[:, index * SIDE:(index + 1) * SIDE]
        uv = uv_image[:, index * SIDE:(index + 1) * SIDE]
        ref = core.flake_field(uv[..., 0].astype(F), uv[..., 1].astype(F), **case)
        mask_error = np.abs(block[..., 2] - ref["mask"])
        assert mask_error.max() == 0.0, f"{name} case {index}: mask differs at {np.argwhere(mask_error > 0)[:3]}"
        error = np.abs(block[..., :2] - ref["normal"][..., :2]).max()
        assert error <= tolerance, f"{name} case {index}: tangent normal off by {error:.3g}"
        if index == 0:  # the case exercises flakes: several, both present and absent, tilted
            assert 0 < ref["mask"].mean() < 1 and np.unique(ref["cell"].reshape(-1, 2), axis=0).shape[0] > 20


@pytest.mark.render
def test_node_group_matches_reference(engine):
    resolution = _case_planes(_group_node)
    aovs = {"uv": "COLOR"} if engine == "cycles" else {}
    result = render.render(aovs=aovs, engine=engine, resolution=resolution)
    assert np.isfinite(result.combined).all()
    if engine == "cycles":
        # same float32 operations; sin, cos, sqrt and normalize round within an ulp or two
        _check_against_reference(result.combined, result.aovs["uv"], name="nodes", tolerance=5e-7)
    else:
        # EEVEE: half-float passes, analytic UV; a pixel near a flake border may fall to the neighbour
        u, v = np.meshgrid((np.arange(SIDE * len(CASES)) + 0.5) / SIDE % 1.0, (np.arange(SIDE)[::-1] + 0.5) / SIDE)
        ref = [core.flake_field(u[:, i * SIDE:(i + 1) * SIDE].astype(F), v[:, i * SIDE:(i + 1) * SIDE].astype(F),
                                **case)["mask"] for i, case in enumerate(CASES)]
        agree = np.mean(np.concatenate(ref, 1) == (result.combined[..., 2] > 0.5))
        assert agree > 0.99, agree  # 1.0 on bpy 5.3.0 and 4.2


@pytest.mark.render
@pytest.mark.osl
def test_osl_matches_reference():
    resolution = _case_planes(_osl_node)
    combined = render.render(osl=True, resolution=resolution).combined
    render.reset()
    _case_planes(_group_node)
    uv = render.render(aovs={"uv": "COLOR"}, resolution=resolution).aovs["uv"]  # AOVs stay empty under OSL
    _check_against_reference(combined, uv, name="osl", tolerance=5e-7)


# ------------------------------------------------------------------------------------------
# the car paint (the Micro-particle paint generator)

def _luminance_spread(result):
    """p99 / median of the lit pixels' luminance: glints make a long bright tail."""
    rgb = result.combined[..., :3][result.combined[..., 3] > 0.5]
    luminance = rgb @ np.array([0.2126, 0.7152, 0.0722])
    return float(np.percentile(luminance, 99) / np.median(luminance))


def _paint_plane(values, lighting, backend="NODES"):
    from bumpkit.addon import generators

    plane = render.uv_plane(size=2.0)
    render.camera_perspective(30.0, azimuth_deg=-90.0, distance=3.0, fov_deg=30.0)
    if lighting == "sun":
        render.sun((0.0, 0.5, -1.0), strength=4.0, angle_deg=0.5)
        render.world_color((0.05, 0.05, 0.05))
    else:
        import bpy

        render.world_environment(f"{bpy.utils.system_resource('DATAFILES')}/studiolights/world/courtyard.exr")
    material, problems = generators.apply([plane], "micro_paint", values, backend=backend)
    assert problems == []
    return material


@pytest.mark.render
@pytest.mark.parametrize("lighting", ["sun", "environment"])
def test_flake_paint_sparkles_where_a_smooth_paint_does_not(addon, lighting):
    """Flakes of about a pixel: the flake paint's bright tail (p99 / median luminance) stands well above
    the same paint without flakes (Density 0: binder and coat only): under a sun about 6 against 1.1,
    under the courtyard environment about 2.9 against 1.2 (32², 4 samples)."""
    options = dict(exact=False, samples=4, resolution=(32, 32))
    spread = {}
    for density in (0.45, 0.0):
        render.reset()
        _paint_plane({"Flake Size": 0.02, "Density": density}, lighting)
        result = render.render(**options)
        assert np.isfinite(result.combined).all()
        spread[density] = _luminance_spread(result)
    assert spread[0.45] > 2.0 * spread[0.0], spread


@pytest.mark.render
@pytest.mark.parametrize("backend, engine", [("nodes", "cycles"), pytest.param("nodes", "eevee", marks=pytest.mark.eevee),
                                             ("osl", "cycles")])  # OSL runs in Cycles only
def test_flake_paint_renders_finite_in_every_engine(addon, backend, engine):
    """Extreme input (flakes far below a pixel, all cells full, untilted flakes) in EEVEE and Cycles."""
    import bpy

    _paint_plane({"Flake Size": 1e-6, "Density": 1.0, "Flake Roughness": 0.0}, "sun", backend.upper())
    bpy.context.scene.render.film_transparent = True  # alpha: the plane's pixels
    result = render.render(exact=False, samples=2, resolution=(16, 16), engine=engine, osl=backend == "osl")
    assert np.isfinite(result.combined).all()
    lit = result.rgb[result.alpha > 0.5]
    assert lit.size and lit.max() > 0.01  # never a black material


@pytest.mark.blender
def test_flake_paint_refuses_bad_input_in_one_line(addon):
    from bumpkit.addon import generators

    plane = render.uv_plane()
    for values, message in (({"Density": 2.0}, "Density=2.0: allowed is 0 to 1 share of cells"),
                            ({"Flake Size": 0.0}, "Flake Size=0.0: allowed is 1e-06 to 1 UV units")):
        with pytest.raises(ValueError) as error:
            generators.apply([plane], "micro_paint", values)
        assert str(error.value) == message
    assert not plane.data.materials  # nothing half-applied


@pytest.mark.blender
def test_micro_paint_keeps_the_sps_paint_as_an_option(addon):
    from bumpkit.addon import generators

    plane = render.uv_plane()
    material, _ = generators.apply([plane], "micro_paint", {"Paint": "SPS", "Samples": "3"})
    assert any(n.bl_idname == "ShaderNodeGroup" and n.node_tree.name.startswith("Bumpkit SPS") for n in material.node_tree.nodes)
    material, _ = generators.apply([plane], "micro_paint", {"Paint": "FLAKES"})
    groups = [n.node_tree.name for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeGroup"]
    assert groups == [f"Bumpkit Flakes ({material.name})"]
    shown = generators.get("micro_paint").shown({"Paint": "FLAKES"})
    assert "Density" in shown and "Samples" not in shown
