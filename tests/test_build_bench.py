# SPDX-License-Identifier: GPL-3.0-or-later
"""``bench build``: its rows, and the structure that keeps a rebuild short (figures, not times)."""

from bumpkit.addon.bench import build


def test_quick_rows_show_loops_stored_once_whatever_the_step_count():
    rows = list(build.rows(quick=True))
    pom = {r["params"]["steps"]: r for r in rows if r["variant"] == "pom group"}
    assert sorted(pom) == list(build.QUICK_POM_STEPS)
    compiled = [pom[steps]["metrics"]["nodes"] for steps in sorted(pom)]
    stored = [pom[steps]["metrics"]["built_nodes"] for steps in sorted(pom)]
    per_stage = (compiled[1] - compiled[0]) / (32 - 8)  # compiled as if flat: in proportion to the steps
    assert per_stage > 7 and compiled[2] - compiled[1] == (64 - 32) * per_stage
    assert stored[-1] - stored[0] < 20 and stored[-1] < compiled[0]  # a stage is stored once
    sidebar = [r for r in rows if r["variant"] in ("parallax from image", "brick wall")]
    assert {r["variant"] for r in sidebar} == {"parallax from image", "brick wall"}
    for r in rows:
        assert r["backend"] == "nodes" and r["seconds"] > 0
        assert r["metrics"]["built_nodes"] < r["metrics"]["nodes"]


def test_a_row_sets_its_settings_before_the_change():
    """The brick wall's Max Steps rows trace by steps: its default, exact bricks, takes no steps."""
    steps, exact = build.generator_rows([("brick_wall", "Max Steps", 64, build.STEPS_TRACING),
                                         ("brick_wall", "Max Steps", 64, {})], repeat=1)
    assert steps["params"]["settings"] == {"Tracing": "STEPS"} and "settings" not in exact["params"]
    assert steps["metrics"]["nodes"] != exact["metrics"]["nodes"]
    table = build.readme_tables({"rows": [steps, exact]})["rebuilds"]
    assert "| brick wall (Tracing steps), Max Steps 32 → 64 |" in table
    assert "| brick wall, Max Steps 32 → 64 |" in table
