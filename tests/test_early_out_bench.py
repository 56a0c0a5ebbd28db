# SPDX-License-Identifier: GPL-3.0-or-later
"""``bench early_out``'s tables: the equal-error rule against linear's chain and the cheapest variant."""

import pytest

from bumpkit.addon.bench import early_out
from bumpkit.node_groups.pom import early_out_stops, hit_stops

pytestmark = pytest.mark.numpy  # nothing is rendered: see conftest


def _row(variant, seconds, p95, p99, search="linear", stops=(), refinement="secant", steps=32, cone_skip=False):
    params = {"relief": "fbm256", "view_deg": 45.0, "steps": steps, "search": search, "refinement": refinement,
              "cpu_seconds": seconds / 2, "fixed_cpu_seconds": 0.01, **({"stops": list(stops)} if stops else {}),
              **({"cone_skip": True} if cone_skip else {}), **({"cone_skip_steps": cone_skip} if cone_skip > 1 else {})}
    return {"backend": "nodes", "variant": variant, "seconds": seconds, "params": params,
            "metrics": {"uv_error_texels_p95": p95, "uv_error_texels_p99": p99}}


def test_the_tables_keep_the_chains_errors_and_pick_the_cheapest_within_them():
    """Branches render the chain's image (the same errors: within); POM only is cheaper but less exact
    (✗, never the best); the cone skip's hit stops are the cheapest within, in a column of their own."""
    report = {"rows": [
        _row("plain UV", 0.1, 10.0, 11.0),
        _row("chain", 1.0, 0.002, 0.015),
        _row("first", 0.6, 0.002, 0.015, stops=early_out_stops(32)),
        _row("hit", 0.5, 0.002, 0.015, stops=hit_stops(32)),
        _row("hit pom", 0.3, 0.00201, 0.015, stops=hit_stops(32), refinement="pom"),
        _row("cone", 0.7, 0.001, 0.01, search="cone", steps=8),
        _row("skip", 0.45, 0.0020001, 0.015, stops=hit_stops(32), cone_skip=True),  # roundings above: within
        _row("skip 2", 0.47, 0.002, 0.015, stops=hit_stops(32), cone_skip=2),
    ]}
    tables = early_out.readme_tables(report)
    assert sorted(tables) == ["cpu", "equal", "pixels"]
    line = tables["equal"].splitlines()[2].split(" | ")
    assert line[4:9] == ["0.60 (0.56)", "-", "0.50 (0.44)", "0.30 (0.22) ✗", "0.70 (0.67)"]
    assert line[9:15] == ["-", "-", "-", "0.45 (0.39)", "0.47 (0.41)", "-"]
    assert line[-1].startswith("0.45: linear branches, cone skip, hit stops")
    pixels = tables["pixels"].splitlines()[2].split(" | ")
    assert pixels[6] == "0.49 (0.44)"  # (0.25 - 0.01) / (0.5 - 0.01), less plain (0.24 - 0.04) / (0.49 - 0.04)


def test_instruction_counts_read_the_kernels_total_and_name_the_variants(tmp_path):
    """The callgrind helper reads the file's totals line (the instructions collected in the kernel)
    and refuses a variant it does not build, naming the ones it does."""
    from bumpkit.addon.bench import instructions

    counts = tmp_path / "callgrind.out"
    counts.write_text("version: 1\ncreator: callgrind\nevents: Ir\nfl=(1) kernel\n0 5\nsummary: 1234567\n"
                      "totals: 1234567\n", encoding="utf-8")
    assert instructions.total_instructions(counts) == 1234567
    (tmp_path / "empty.out").write_text("events: Ir\n", encoding="utf-8")
    with pytest.raises(ValueError, match="no totals line"):
        instructions.total_instructions(tmp_path / "empty.out")
    assert "branches, 8 hit stops" in instructions._variants()
    with pytest.raises(SystemExit, match="allowed are 'plain UV'"):
        instructions.main(["no such shader"])
