# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit bench TECHNIQUE --cases``: only the chosen cases, refused clearly where a bench has none."""

import pytest

from bumpkit.addon import bench
from bumpkit.addon.bench import cost

pytestmark = pytest.mark.numpy  # nothing is rendered: see conftest


def test_unknown_cases_are_refused_in_one_line():
    with pytest.raises(ValueError, match=r"^cases=parallax cones: allowed are principled, brick_wall, "):
        list(cost.rows(True, cases=["parallax", "parallax cones"]))


def test_a_bench_without_cases_refuses_the_filter(tmp_path):
    with pytest.raises(ValueError, match=r"--cases with technique='cone': this bench has no cases to choose"):
        bench.run("cone", tmp_path / "cone.json", quick=True, cases=["fbm256"])
    assert not list(tmp_path.iterdir())



def test_rounds_are_refused_outside_the_cost_bench_and_out_of_range(tmp_path):
    with pytest.raises(ValueError, match=r"--rounds with technique='cone': allowed only for the cost bench"):
        bench.run("cone", tmp_path / "cone.json", quick=True, rounds=3)
    with pytest.raises(ValueError, match=r"^rounds=0: allowed is a whole number from 1 to 20$"):
        list(cost.rows(True, cases=["principled"], rounds=0))
    assert not list(tmp_path.iterdir())


def test_rounds_give_the_median_ratio_to_the_principled_timed_beside_each_round():
    def measured(seconds, plain):  # what one case's process returns, its other figures left out
        return {"seconds": seconds, "cpu_seconds": 2 * seconds, "principled_seconds": plain,
                "principled_cpu_seconds": 2 * plain, "peak_rss_mb": 400.0 + seconds, "nodes": 7}

    merged = cost._timed_rounds([measured(3.0, 2.0), measured(1.2, 1.0), measured(9.0, 3.0)])
    assert merged["cycles_ratio"] == merged["cycles_cpu_ratio"] == 1.5  # of 1.5, 1.2 and 3.0
    assert (merged["cycles_ratio_min"], merged["cycles_ratio_max"]) == (1.2, 3.0)
    assert merged["cycles_cpu_ratio_rounds"] == [1.5, 1.2, 3.0]
    assert merged["rounds"] == 3 and merged["seconds"] == 3.0 and merged["peak_rss_mb"] == 409.0
    assert merged["nodes"] == 7 and "principled_seconds" not in merged
    one = cost._timed_rounds([measured(3.0, 2.0)])
    assert one["cycles_ratio"] == 1.5 and "rounds" not in one and "cycles_ratio_min" not in one


def test_a_report_with_rounds_keeps_each_rounds_ratios_with_the_rows_parameters(monkeypatch):
    """The rows' path from the processes' results to the report, the processes replaced by their
    results (what a round of renders returns; the renders themselves are the cost bench's)."""
    timings = iter([(2.0, 2.0), (2.4, 2.0), (3.0, 2.0)])

    def run_case(case, engine, resolution, fidelity):
        if engine == "eevee":
            return {name: 1.5 for name in case}
        seconds, plain = next(timings)
        return {"seconds": seconds, "cpu_seconds": seconds, "principled_seconds": plain,
                "principled_cpu_seconds": plain, "peak_rss_mb": 400.0, "nodes": 2, "nodes_expanded": 2,
                "build_seconds": 0.01}

    monkeypatch.setattr(cost, "run_case", run_case)
    (principled,) = cost.rows(True, cases=["principled"], rounds=3)
    assert principled["metrics"]["cycles_cpu_ratio"] == 1.2 and principled["metrics"]["rounds"] == 3
    assert principled["params"]["cycles_cpu_ratio_rounds"] == [1.0, 1.2, 1.5]
    assert "cycles_cpu_ratio_rounds" not in principled["metrics"]
