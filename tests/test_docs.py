# SPDX-License-Identifier: GPL-3.0-or-later
"""The README tells the truth: its option tables come from the code, its bench figures from the
committed bench reports."""

import re

import pytest

import bumpkit
from bumpkit.addon import docs, generators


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


def test_readme_bench_figures_are_those_of_the_committed_reports():
    """The bench tables are made from bench/*.json: a figure edited by hand (or a report
    re-run without `python -m bumpkit docs`) makes the README check fail."""
    text = docs.README.read_text(encoding="utf-8")
    for technique, names in (("pom", ("views", "reliefs", "cameras", "mesh", "eevee")),
                              ("brick", ("steps", "refinements"))):
        tables = docs.bench_tables(technique)
        for name in names:
            assert f"<!-- bench:{technique}-{name} -->\n{tables[name]}<!-- /bench -->" in text
    block = text.index("<!-- bench:pom-views -->")
    figure = re.compile(r"\d+\.\d+").search(text, block)
    edited = text[:figure.start()] + str(float(figure.group()) + 1) + text[figure.end():]
    assert docs.render_readme(edited) == text


def test_a_bench_block_naming_no_table_is_refused():
    with pytest.raises(ValueError, match="bench:pom-nothing"):
        docs.render_readme("<!-- bench:pom-nothing -->\n<!-- /bench -->\n")


@pytest.mark.parametrize("technique, heading", [("pom", "### Procedural brick"), ("brick", "### Normals from height")])
def test_readme_prose_around_the_bench_tables_cites_only_their_figures(technique, heading):
    """Every decimal figure written among and after a technique's bench tables (the set-up
    comes before them) is one of those tables' figures."""
    text = docs.README.read_text(encoding="utf-8")
    start = text.index(f"<!-- bench:{technique}-")
    section = text[start:text.index(heading, start)]
    prose = re.sub(r"<!-- bench:.*?<!-- /bench -->", "", section, flags=re.DOTALL)
    figures = set(re.findall(r"\d+\.\d+(?:e-?\d+)?", "".join(docs.bench_tables(technique).values())))
    cited = re.findall(r"(?<![\w.])\d+\.\d+(?:e-?\d+)?", prose)
    assert cited and set(cited) <= figures, sorted(set(cited) - figures)
