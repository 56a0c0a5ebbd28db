# SPDX-License-Identifier: GPL-3.0-or-later
"""The README's generated tables: generator options from their definitions, bench figures
from the committed bench reports.

An options table stands between ``<!-- options:KEY -->`` and ``<!-- /options -->`` in
README.md, a bench table between ``<!-- bench:TECHNIQUE-NAME -->`` and ``<!-- /bench -->``
(made by the technique's ``readme_tables(report)`` from ``bench/TECHNIQUE.json``).
``python -m bumpkit docs`` rewrites them, ``--check`` fails when one is out of date (a test
runs that check, so the README cannot drift from the code or from the measured figures).
"""

import json

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"
_BLOCK = re.compile(r"(<!-- options:(\w+) -->\n).*?(<!-- /options -->)", re.DOTALL)
_BENCH_BLOCK = re.compile(r"(<!-- bench:(\w+)-([\w-]+) -->\n).*?(<!-- /bench -->)", re.DOTALL)
BENCH_DIR = README.parent / "bench"


def _number(value):
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")
    if isinstance(value, (tuple, list)):
        return "(" + ", ".join(_number(v) for v in value) + ")"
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


def render_readme(text, bench_dir=BENCH_DIR):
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
            raise ValueError(f"README block bench:{technique}-{name}: {technique} makes the tables "
                             f"{', '.join(sorted(tables[technique]))}")
        return match.group(1) + tables[technique][name] + match.group(4)

    return _BENCH_BLOCK.sub(fill_bench, _BLOCK.sub(fill, text))


def add_command(subparsers):
    parser = subparsers.add_parser("docs", help="refresh the README's generated tables (options, bench figures)",
                                   description="Rewrite the option tables of README.md from the generators "
                                               "and its bench tables from bench/*.json.")
    parser.add_argument("--check", action="store_true", help="only check; exit 1 when a table is out of date")
    parser.add_argument("--readme", default=str(README), help="the README to update")
    parser.set_defaults(run=run, command_name="docs")


def run(args):
    path = Path(args.readme)
    text = path.read_text(encoding="utf-8")
    fresh = render_readme(text)
    if args.check:
        if fresh != text:
            print(f"{path}: generated tables are out of date; run python -m bumpkit docs")
            return 1
        return 0
    path.write_text(fresh, encoding="utf-8")
    print(f"updated {path}")
    return 0
