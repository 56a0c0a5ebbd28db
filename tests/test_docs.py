# SPDX-License-Identifier: GPL-3.0-or-later
"""The README tells the truth: its option tables come from the code, its bench figures from the
committed bench reports."""

import re

import pytest

import bumpkit
from bumpkit.addon import bench, docs, generators


def test_readme_generator_tables_are_current():
    bumpkit.register()
    try:
        text = docs.README.read_text(encoding="utf-8")
        assert docs.render_readme(text) == text, "run `python -m bumpkit docs` to refresh README.md"
        for generator in generators.generators():
            assert f"<!-- options:{generator.key} -->" in text, f"README has no table for {generator.label}"
    finally:
        bumpkit.unregister()


def test_tables_follow_a_changed_default():
    generator = generators.get("parallax")
    table = docs.table(generator)
    assert "| Max Steps | steps | 32 | 1 … 128 |" in table
    assert "| Refinement |  | `pom` | `none`, `pom`, `binary`, `secant` |" in table


@pytest.mark.parametrize("technique", sorted(bench.TECHNIQUES))
def test_every_bench_table_is_made_from_its_committed_report(technique):
    """A bench's README tables are made from bench/TECHNIQUE.json: a figure edited by hand (or a
    report re-run without `python -m bumpkit docs`) makes the README check fail, and every
    table the bench makes stands in the README."""
    text = docs.README.read_text(encoding="utf-8")
    tables = docs.bench_tables(technique)
    assert tables, f"{technique} makes no README table"
    for name, table in tables.items():
        assert f"<!-- bench:{technique}-{name} -->\n{table}<!-- /bench -->" in text, \
            f"README has no current block bench:{technique}-{name}; run `python -m bumpkit docs`"
    block = text.index(f"<!-- bench:{technique}-")
    figure = re.compile(r"\d+(\.\d+)?").search(text, text.index("|---", block))
    edited = text[:figure.start()] + str(float(figure.group()) + 1) + text[figure.end():]
    assert docs.render_readme(edited) == text


def test_make_bench_runs_every_bench_then_the_tables():
    makefile = (docs.README.parent / "Makefile").read_text(encoding="utf-8")
    listed = re.search(r"^BENCHES := (.*)$", makefile, re.MULTILINE).group(1).split()
    assert sorted(listed) == sorted(bench.TECHNIQUES)
    recipe = makefile[makefile.index("\nbench:"):]
    assert "bumpkit bench $$technique --out bench/$$technique.json" in recipe
    assert "bumpkit docs" in recipe


@pytest.mark.parametrize("technique", sorted(bench.TECHNIQUES))
def test_every_bench_has_its_committed_report_and_plots(technique):
    report = docs.BENCH_DIR / f"{technique}.json"
    assert report.is_file(), f"no committed report {report.name}: run `make bench BENCHES={technique}`"
    suffixes = getattr(bench.load(technique), "PLOTS", None) or {"": None}
    for suffix in suffixes:
        assert (docs.BENCH_DIR / f"{technique}{suffix}.png").is_file(), f"no plot {technique}{suffix}.png"


def test_a_bench_block_naming_no_table_is_refused():
    with pytest.raises(ValueError, match="bench:pom-nothing"):
        docs.render_readme("<!-- bench:pom-nothing -->\n<!-- /bench -->\n")


@pytest.mark.parametrize("technique", sorted(bench.TECHNIQUES))
def test_readme_text_after_the_bench_tables_cites_only_their_figures(technique):
    """Every decimal figure written among and after a bench's tables, up to the next heading (the
    set-up comes before them; targets such as "≤ 2.5 s" are not figures), is one of the
    figures of the tables in that section."""
    text = docs.README.read_text(encoding="utf-8")
    sections = [techniques for techniques, _ in docs.bench_sections(text) if technique in techniques]
    assert len(sections) == 1, f"the tables of {technique} stand in {len(sections)} README sections"
    assert docs.uncited_figures(text).get(sections[0]) is None, docs.uncited_figures(text)[sections[0]]


def test_a_figure_not_in_the_tables_is_found():
    table = docs.bench_tables("dspatch")["oracle"]
    text = (f"## DSPatchmaps\n\n<!-- bench:dspatch-oracle -->\n{table}<!-- /bench -->\n\n"
            "The oracle is 96.6× slower (target ≥ 100.5×, bpy 5.3.0), 97.1× in another run.\n\n## Next\n\n3.25\n")
    assert docs.uncited_figures(text) == {("dspatch",): ["97.1"]}
