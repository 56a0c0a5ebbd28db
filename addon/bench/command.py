# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit bench <technique>``: error against run time, as JSON and a PNG plot."""

from . import TECHNIQUES, run as run_bench


def add_command(subparsers):
    parser = subparsers.add_parser(
        "bench", help="measure error against run time of a technique",
        description="Benchmark one technique: writes a JSON report and a PNG plot next to it.")
    parser.add_argument("technique", choices=sorted(TECHNIQUES), help="what to measure")
    parser.add_argument("--out", help="JSON report (default bench/<technique>.json); the plot goes next to it")
    parser.add_argument("--quick", action="store_true", help="a reduced grid that runs in at most 90 s")
    parser.add_argument("--cases", help="only these cases, comma-separated (benches with named cases: cost); "
                                       "give --out too, so the full report stays")
    parser.add_argument("--rounds", type=int, default=1,
                        help="run every case this many times in turn and report the median ratio (cost bench)")
    parser.add_argument("--plot-only", action="store_true", help="only draw the plot again from an existing report")
    parser.set_defaults(run=run, command_name="bench")


def run(args):
    out = args.out or f"bench/{args.technique}.json"
    if args.plot_only:
        import json
        from pathlib import Path

        from . import plot_all

        if not Path(out).is_file():
            raise ValueError(f"--out={out!r}: no report to plot; run the bench first")
        for png in plot_all(json.loads(Path(out).read_text(encoding="utf-8")), out):
            print(f"wrote {png}")
        return 0
    cases = None
    if args.cases is not None:
        cases = [case.strip() for case in args.cases.split(",") if case.strip()]
        if not args.out:
            raise ValueError(f"--cases={args.cases!r}: give --out as well (the default report is the full run's)")
    report = run_bench(args.technique, out, quick=args.quick, cases=cases, rounds=args.rounds)
    print(f"wrote {out} ({len(report['rows'])} rows) and its plot")
    return 0
