# SPDX-License-Identifier: GPL-3.0-or-later
"""The stage figures of ``bumpkit.addon.bench.grazing``: what a ray pays in a tree of early outs and
the instruction model's share of the chain."""

import numpy as np
import pytest

from bumpkit.addon.bench import grazing
from bumpkit.addon.core import pom as core

pytestmark = pytest.mark.numpy  # nothing is rendered: see conftest


def test_a_ray_pays_every_stage_up_to_the_first_stop_at_or_after_its_hit():
    searched = np.array([0, 1, 2, 3, 5, 6, 8])
    assert grazing.stages_paid(searched, (2, 5), 8).tolist() == [2, 2, 2, 5, 5, 8, 8]
    assert grazing.stages_paid(searched, range(1, 8), 8).tolist() == [1, 1, 2, 3, 5, 6, 8]  # a stop at every stage
    assert grazing.stages_paid(searched, (), 8).tolist() == [8] * 7  # one chain


def test_the_instruction_model_gives_the_chain_its_own_cost_and_charges_cone_steps_and_secant_steps():
    assert grazing.instruction_share(np.full(10, 32)) == pytest.approx(1, abs=1e-3)
    half = (grazing.CHAIN / 2 - grazing.OUTSIDE_STAGES) / grazing.STAGE  # the stages of half the chain
    assert half == pytest.approx(10.8, abs=0.05)
    assert grazing.instruction_share([half]) == pytest.approx(0.5)
    two = grazing.instruction_share([8], cone_steps=2) - grazing.instruction_share([8])
    assert two * grazing.CHAIN == pytest.approx(grazing.CONE_SKIP_FIRST + grazing.CONE_SKIP_NEXT)
    assert (grazing.instruction_share([8]) - grazing.instruction_share([8], secant_steps=1)) * grazing.CHAIN == \
        pytest.approx(2 * grazing.SECANT_STEP)


def test_numpy_takes_more_cone_steps_only_inside_the_diagnosis():
    allowed = core.CONE_SKIP_STEPS
    with grazing._numpy_cone_steps(4):
        assert core.check_cone_skip_steps(4) == 4
    assert core.CONE_SKIP_STEPS == allowed
    with pytest.raises(ValueError, match="cone_skip_steps=4"):
        core.check_cone_skip_steps(4)


@pytest.mark.blender
def test_the_instruction_counts_trace_a_cone_search_over_its_cone_map():
    """The callgrind helper's cone-search variants read the relief's cone map (height and cone
    ratio), the linear ones its height image."""
    from bumpkit.addon.bench import instructions
    from bumpkit.addon.bench.cone import traced_image
    from bumpkit.addon.bench.pom import relief_named

    relief = relief_named("fbm256")
    cone_variants = [v for v in instructions._variants().values() if v and v[1] == "cone"]
    assert cone_variants
    for steps, search, kind, *_ in cone_variants:
        image = traced_image(relief, search, kind)
        assert image.name.endswith("-cones.exr") and image.channels >= 2
    assert traced_image(relief, "linear", None).name == "fbm256.exr"


def test_the_best_stops_pay_fewest_stages_of_every_placement():
    import itertools

    rng = np.random.default_rng(3)
    searched = np.concatenate([[0] * 20, rng.integers(1, 4, 50), rng.integers(6, 12, 30), [12] * 5])
    best = grazing.best_stops(searched, 3, 12)
    least = min(grazing.stages_paid(searched, stops, 12).mean() for stops in itertools.combinations(range(1, 12), 3))
    assert grazing.stages_paid(searched, best, 12).mean() == pytest.approx(least)
    assert len(best) == 3 and all(1 <= k < 12 for k in best)


def test_no_conservative_cone_is_wider_than_its_steepest_rise_allows():
    """On a plane rising 0.25 per UV unit along U and along V the steepest rise is to the diagonal
    neighbour (0.354 per UV unit: cones of at most 2.83), and an exact bake's cones are that wide
    inside; a flat map allows the widest."""
    from bumpkit.addon.core import cone

    size = 32
    rows, columns = np.mgrid[0:size, 0:size]
    ramp = ((columns - rows + size) / (2 * size) * 0.5).astype(np.float32)  # rises to the right and up
    bound = grazing.rising_slope_bound(ramp)
    assert bound[5:-5, 5:-5] == pytest.approx(2 * 2 / np.sqrt(2), rel=1e-5)
    baked = cone.cone_ratios(ramp, wrap=False, bilinear=False, exact_radius=size)  # every texel compared
    assert (baked <= bound * (1 + 1e-5)).all()
    assert baked[8:-8, 8:-8] == pytest.approx(bound[8:-8, 8:-8], rel=1e-4)
    assert (grazing.rising_slope_bound(np.zeros((8, 8))) == cone.CONE_MAX).all()


@pytest.mark.parametrize("name", ["flat", "constant 1", "spike"])
def test_four_cone_steps_stay_finite_on_extreme_maps_at_89_degrees(name):
    from bumpkit.addon.core import cone

    image = {"flat": np.zeros((16, 16)), "constant 1": np.ones((16, 16)), "spike": np.zeros((16, 16))}[name]
    if name == "spike":
        image[8, 8] = 1.0
    angle = np.radians(89.0)
    rng = np.random.default_rng(0)
    uv = rng.random((200, 2)).astype(np.float32)
    view = np.tile(np.array([np.sin(angle), 0.0, np.cos(angle)], np.float32), (200, 1))
    ratios = cone.cone_ratios(image, wrap=False)
    with grazing._numpy_cone_steps(4):
        traced = core.trace(core.bilinear_sampler(image, wrap=False), uv, view, depth=0.05, refinement="secant",
                            refine_steps=3, clamp_uv=True, cone_skip=True, cone_skip_steps=4,
                            sample_cone=core.bilinear_sampler(ratios, wrap=False))
    assert np.isfinite(traced.uv).all() and np.isfinite(traced.height).all()
    assert ((traced.height >= 0) & (traced.height <= 1)).all()
    assert grazing.rising_slope_bound(image).min() > 0


def test_scenes_are_relief_view_pairs_and_bad_ones_are_refused_in_one_line():
    assert grazing.parse_scenes("fbm256:70, brick:45") == [("fbm256", 70.0), ("brick", 45.0)]
    for bad in ("fbm256", "fbm256:90", "fbm256:steep", ":70", "fbm256:nan"):
        with pytest.raises(ValueError, match=r"^--scenes=.*: allowed are relief:view pairs"):
            grazing.parse_scenes(bad)
