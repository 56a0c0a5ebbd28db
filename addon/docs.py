# SPDX-License-Identifier: GPL-3.0-or-later
"""The generated tables of the documentation (README.md and docs/*.md): generator options
from their definitions, bench figures from the committed bench reports.

An options table stands between ``<!-- options:KEY -->`` and ``<!-- /options -->``, a bench
table between ``<!-- bench:TECHNIQUE-NAME -->`` and ``<!-- /bench -->`` (made by the
technique's ``readme_tables(report)`` from ``bench/TECHNIQUE.json``), in any of those files;
the README's ``<!-- headlines -->`` block copies one cell each of a few bench tables (HEADLINES).
``python -m bumpkit docs`` rewrites them, ``--check`` fails when one is out of date (a test
runs that check, so the documentation cannot drift from the code or from the measured figures).
Both also fail when the text after a section's bench tables cites a decimal figure none of them
shows. A new bench adds its ``readme_tables`` and its blocks; nothing here changes.
"""

import json

import re
from pathlib import Path

from .core.params import number_text

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS_DIR = ROOT / "docs"
_BLOCK = re.compile(r"(<!-- options:(\w+) -->\n).*?(<!-- /options -->)", re.DOTALL)
_BENCH_BLOCK = re.compile(r"(<!-- bench:(\w+)-([\w-]+) -->\n).*?(<!-- /bench -->)", re.DOTALL)
_HEADLINE_BLOCK = re.compile(r"(<!-- headlines -->\n).*?(<!-- /headlines -->)", re.DOTALL)
BENCH_DIR = ROOT / "bench"


def documents():
    """The files holding generated tables: README.md, then docs/*.md by name."""
    return [README, *sorted(DOCS_DIR.glob("*.md"))]


def _number(value):
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (tuple, list)):
        return "(" + ", ".join(_number(v) for v in value) + ")"
    if isinstance(value, (int, float)):
        return number_text(value)
    return str(value)


def option_rows(generator):
    from .generators import Choice, ImageOption, default_value

    rows = []
    for option in generator.options:
        if isinstance(option, Choice):
            values = ", ".join(f"`{value}`" for value, _, _ in option.items)
            rows.append((option.name, "", f"`{option.default}`", values, option.description))
        elif isinstance(option, ImageOption):
            rows.append((option.name, "image", "none", "any image", option.description))
        elif option.socket_type == "NodeSocketBool":
            rows.append((option.name, "", _number(bool(option.default)), "on, off", option.description))
        else:
            rows.append((option.name, option.unit, _number(default_value(option)),
                         f"{_number(option.min)} … {_number(option.max)}", option.description))
    return rows


def table(generator):
    lines = ["| option | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in option_rows(generator)]
    return "\n".join(lines) + "\n"


def bench_tables(technique, bench_dir=BENCH_DIR):
    """{name: markdown table} of a technique's README tables, from its committed report."""
    from .bench import load

    report = json.loads((Path(bench_dir) / f"{technique}.json").read_text(encoding="utf-8"))
    return load(technique).readme_tables(report)


# The README's summary of the benches: one cell of a bench table each, copied from the table
# (technique, table, the row's first cells, the column's header, what the cell measures).
HEADLINES = (
    ("pom", "views", ("32+secant",), "45°: p95 / p99 / max",
     "hit UV error in texels, fBm 256², 32 steps + secant, 45° (p95 / p99 / max)"),
    ("pom", "views", ("32+secant",), "70°: p95 / p99 / max", "the same at 70°"),
    ("brick", "refinements", ("0 texels", "pom"), "70°, 32 steps: wrong % (side wall + other) / p99",
     "hard-edged brick, 32 steps + pom, 70°: wrong-label pixels % (side walls + other) / p99 UV error"),
    ("normals", "schemes", ("4",), "smooth field mean / p95 °", "scheme 4, smooth field: normal error mean / p95 °"),
    ("normals", "schemes", ("Blender's Bump node",), "smooth field mean / p95 °",
     "Blender's Bump node, the same field: mean / p95 °"),
    ("sps", "samples", ("sphere, sun",), "N = 9", "sun-lit sphere, 9 normals: rel. RMSE to the converged mixture"),
    ("sps", "samples", ("sphere, sun",), "Principled, fitted anisotropy",
     "the same with a fitted anisotropic Principled BSDF"),
    ("patterns", "views", ("rivets",), "normal error p95 °", "rivets against dense meshes: normal p95 ° at 0° / 45° / 70°"),
    ("render", "filters", ("exact", "256²"), "max error (UV, u²)", "exact mode, 256²: max error of UV and u²"),
)


def table_cell(table, row, column):
    """The cell of Markdown ``table`` in the row whose first cells are ``row`` and the column
    headed ``column``; ValueError naming what is missing."""
    lines = [[cell.strip() for cell in line.strip().strip("|").split(" | ")] for line in table.strip().splitlines()]
    header, rows = lines[0], lines[2:]
    if column not in header:
        raise ValueError(f"column {column!r}: not in the table ({', '.join(header)})")
    for cells in rows:
        if tuple(cells[:len(row)]) == tuple(row):
            return cells[header.index(column)]
    raise ValueError(f"row {' | '.join(row)!r}: not in the table")


def headline_table(bench_dir=BENCH_DIR):
    """The README's summary: per entry of HEADLINES its cell, the technique's chapter linked."""
    from .bench import markdown_table

    lines = []
    for technique, name, row, column, measure in HEADLINES:
        try:
            cell = table_cell(bench_tables(technique, bench_dir)[name], row, column)
        except (KeyError, ValueError) as error:
            raise ValueError(f"headline {technique}-{name}: {error}") from None
        lines.append((f"`{technique}`", measure, cell))
    return markdown_table(("bench", "measured", "figure"), lines)


_HEADING = re.compile(r"^#{1,6} ", re.MULTILINE)
# A figure the text cites: a decimal, not part of a version (5.3.0) and not a target (≤ 2.5 s).
_CITED_FIGURE = re.compile(r"(?<![\w.])(?<![≤≥<>] )\d+\.\d+(?:e-?\d+)?(?!\.?\d)")
_TABLE_FIGURE = re.compile(r"\d+\.\d+(?:e-?\d+)?")


def bench_sections(text):
    """[(techniques, prose)]: per section of ``text`` holding bench blocks, the techniques of those
    blocks and the text from its first block to the next heading, blocks left out (the set-up
    before the first table describes the bench; what follows reports its figures)."""
    sections = []
    position = 0
    while (match := _BENCH_BLOCK.search(text, position)) is not None:
        heading = _HEADING.search(text, match.start())
        end = heading.start() if heading else len(text)
        blocks = list(_BENCH_BLOCK.finditer(text, match.start(), end))
        techniques = tuple(dict.fromkeys(block.group(2) for block in blocks))
        sections.append((techniques, _BENCH_BLOCK.sub("", text[match.start():end])))
        position = end
    return sections


def uncited_figures(text, bench_dir=BENCH_DIR):
    """{techniques: [figure, …]}: decimal figures the text after a section's bench tables cites
    that none of those tables shows (a figure copied by hand, or left from an older report)."""
    problems = {}
    for techniques, prose in bench_sections(text):
        shown = set()
        for technique in techniques:
            shown.update(_TABLE_FIGURE.findall("".join(bench_tables(technique, bench_dir).values())))
        missing = [figure for figure in _CITED_FIGURE.findall(prose) if figure not in shown]
        if missing:
            problems[techniques] = list(dict.fromkeys(missing))
    return problems


def render_document(text, bench_dir=BENCH_DIR):
    """``text`` with every options block filled from its generator and every bench block from
    its technique's report in ``bench_dir``."""
    from . import generators

    def fill(match):
        return match.group(1) + table(generators.get(match.group(2))) + match.group(3)

    tables = {}

    def fill_bench(match):
        technique, name = match.group(2), match.group(3)
        if technique not in tables:
            tables[technique] = bench_tables(technique, bench_dir)
        if name not in tables[technique]:
            raise ValueError(f"block bench:{technique}-{name}: {technique} makes the tables "
                             f"{', '.join(sorted(tables[technique]))}")
        return match.group(1) + tables[technique][name] + match.group(4)

    text = _BENCH_BLOCK.sub(fill_bench, _BLOCK.sub(fill, text))
    if _HEADLINE_BLOCK.search(text):
        headlines = headline_table(bench_dir)
        text = _HEADLINE_BLOCK.sub(lambda match: match.group(1) + headlines + match.group(2), text)
    return text


def add_command(subparsers):
    parser = subparsers.add_parser("docs", help="refresh the generated tables of README.md and docs/*.md",
                                   description="Rewrite the option tables of README.md and docs/*.md from the "
                                               "generators and their bench tables from bench/*.json.")
    parser.add_argument("--check", action="store_true", help="only check; exit 1 when a table is out of date")
    parser.add_argument("files", nargs="*", metavar="FILE",
                        help="the Markdown files to update (default: README.md and docs/*.md)")
    parser.set_defaults(run=run, command_name="docs")


def run(args):
    paths = [Path(name) for name in args.files] or documents()
    for path in paths:
        if not path.is_file():
            raise ValueError(f"FILE {path}: no such file; allowed are Markdown files such as README.md, docs/*.md")
    texts = {path: path.read_text(encoding="utf-8") for path in paths}
    fresh = {path: render_document(text) for path, text in texts.items()}  # every file, before any write
    stale_files = [path for path in paths if fresh[path] != texts[path]]
    if args.check and stale_files:
        for path in stale_files:
            print(f"{path}: generated tables are out of date; run python -m bumpkit docs")
        return 1
    if not args.check:
        from .files import atomic_output

        for path in stale_files:
            with atomic_output(path) as tmp:  # an interrupted write leaves the file as it was
                tmp.write_text(fresh[path], encoding="utf-8")
            print(f"updated {path}")
        if not stale_files:
            print("every generated table is up to date")
    status = 0
    for path in paths:
        for techniques, figures in uncited_figures(fresh[path]).items():
            reports = ", ".join(f"bench/{technique}.json" for technique in techniques)
            print(f"{path}: the text after the {'/'.join(techniques)} tables cites {', '.join(figures)}, "
                  f"not in {reports}: correct the text")
            status = 1
    return status
