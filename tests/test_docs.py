# SPDX-License-Identifier: GPL-3.0-or-later
"""The README and docs/*.md tell the truth: their option tables come from the code, their bench
figures from the committed bench reports."""

import argparse
import re

import pytest

import bumpkit
from bumpkit.addon import bench, docs, generators

pytestmark = pytest.mark.numpy  # text and reports only: no Blender file (see conftest)


def _texts():
    return {path.relative_to(docs.ROOT).as_posix(): path.read_text(encoding="utf-8") for path in docs.documents()}


def test_the_documents_are_the_readme_and_every_docs_chapter():
    names = list(_texts())
    assert names[0] == "README.md"
    assert "docs/benchmarks.md" in names and "docs/sidebar.md" in names


@pytest.mark.blender  # registers the extension, whose generators have option tables
def test_generated_tables_are_current():
    bumpkit.register()
    try:
        texts = _texts()
        for name, text in texts.items():
            assert docs.render_document(text) == text, f"run `python -m bumpkit docs` to refresh {name}"
        for generator in generators.generators():
            holders = [name for name, text in texts.items() if f"<!-- options:{generator.key} -->" in text]
            assert len(holders) == 1, f"the option table of {generator.label} stands in {holders or 'no file'}"
    finally:
        bumpkit.unregister()


def test_tables_follow_a_changed_default():
    generator = generators.get("parallax")
    table = docs.table(generator)
    assert "| Max Steps | steps | 32 | 1 … 128 |" in table
    assert "| Refinement |  | `pom` | `none`, `pom`, `binary`, `secant` |" in table


@pytest.mark.parametrize("technique", sorted(bench.TECHNIQUES))
def test_every_bench_table_is_made_from_its_committed_report(technique):
    """A bench's tables are made from bench/TECHNIQUE.json: a figure edited by hand (or a
    report re-run without `python -m bumpkit docs`) makes the check fail, and every table the
    bench makes stands, current, in the README or a docs chapter."""
    texts = _texts()
    tables = docs.bench_tables(technique)
    assert tables, f"{technique} makes no table"
    for name, table in tables.items():
        block = f"<!-- bench:{technique}-{name} -->\n{table}<!-- /bench -->"
        assert any(block in text for text in texts.values()), \
            f"no file has a current block bench:{technique}-{name}; run `python -m bumpkit docs`"
    for text in texts.values():
        if f"<!-- bench:{technique}-" in text:
            block = text.index(f"<!-- bench:{technique}-")
            figure = re.compile(r"\d+(\.\d+)?").search(text, text.index("|---", block))
            edited = text[:figure.start()] + str(float(figure.group()) + 1) + text[figure.end():]
            assert docs.render_document(edited) == text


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
        docs.render_document("<!-- bench:pom-nothing -->\n<!-- /bench -->\n")


@pytest.mark.parametrize("technique", sorted(bench.TECHNIQUES))
def test_text_after_the_bench_tables_cites_only_their_figures(technique):
    """Every decimal figure written among and after a bench's tables, up to the next heading (the
    set-up comes before them; targets such as "≤ 2.5 s" are not figures), is one of the
    figures of the tables in that section, in the README and in every docs chapter. A file
    shows a bench's tables in one section at most (the README repeats a few headline tables
    of the chapters)."""
    holders = 0
    for name, text in _texts().items():
        sections = [techniques for techniques, _ in docs.bench_sections(text) if technique in techniques]
        assert len(sections) <= 1, f"the tables of {technique} stand in {len(sections)} sections of {name}"
        if sections:
            holders += 1
            uncited = docs.uncited_figures(text).get(sections[0])
            assert uncited is None, f"{name}: {uncited}"
    assert holders, f"no file shows the tables of {technique}"


def test_a_figure_not_in_the_tables_is_found():
    table = docs.bench_tables("dspatch")["oracle"]
    text = (f"## DSPatchmaps\n\n<!-- bench:dspatch-oracle -->\n{table}<!-- /bench -->\n\n"
            "The oracle is 96.6× slower (target ≥ 100.5×, bpy 5.3.0), 97.1× in another run.\n\n## Next\n\n3.25\n")
    assert docs.uncited_figures(text) == {("dspatch",): ["97.1"]}


def test_docs_fills_every_file_or_none(tmp_path, capsys):
    """`python -m bumpkit docs FILE…` renders every file before it writes one: a bad block in
    the second file leaves the first one as it was; once fixed, both are filled."""
    table = docs.bench_tables("normals")["schemes"]
    stale = "# A\n\n<!-- bench:normals-schemes -->\n| old |\n<!-- /bench -->\n"
    first, second = tmp_path / "a.md", tmp_path / "b.md"
    first.write_text(stale, encoding="utf-8")
    second.write_text("<!-- bench:normals-nothing -->\n<!-- /bench -->\n", encoding="utf-8")
    args = argparse.Namespace(files=[str(first), str(second)], check=False)
    with pytest.raises(ValueError, match="bench:normals-nothing"):
        docs.run(args)
    assert first.read_text(encoding="utf-8") == stale
    second.write_text(stale, encoding="utf-8")
    assert docs.run(argparse.Namespace(files=[str(first), str(second)], check=True)) == 1
    assert docs.run(args) == 0
    for path in (first, second):
        assert path.read_text(encoding="utf-8") == f"# A\n\n<!-- bench:normals-schemes -->\n{table}<!-- /bench -->\n"
    assert sorted(tmp_path.iterdir()) == [first, second]  # no temporary file left
    assert docs.run(argparse.Namespace(files=[str(first)], check=True)) == 0
    with pytest.raises(ValueError, match="FILE .*missing.md: no such file"):
        docs.run(argparse.Namespace(files=[str(tmp_path / "missing.md")], check=True))
