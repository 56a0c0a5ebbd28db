# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m bumpkit`` and ``blender --command bumpkit``: one parser, subcommands by module.

Each module in ``COMMAND_MODULES`` defines ``add_command(subparsers)``, which adds its
subparser and sets ``run=`` (a function of the parsed arguments returning an exit status).
Bad input raises ``ValueError``; it is printed as one line and the exit status is 2.
"""

import argparse
import importlib
import sys

COMMAND_MODULES = (
    ".render.command",
    ".bench.command",
    ".assets_command",
    ".docs",
    ".patchmap_command",
    ".normals_command",
    ".patterns_osl",
    ".farm.command",
)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="bumpkit",
        description="Bumpkit: bump-mapping material generators for Blender, from the command line.")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name, __package__).add_command(subparsers)
    return parser


def main(argv=None):
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return int(args.run(args) or 0)
    except ValueError as error:
        print(f"bumpkit {args.command_name}: error: {error}", file=sys.stderr)
        return 2


def blender_command(argv):
    """The handler of ``blender --command bumpkit ...`` (registered by the add-on)."""
    try:
        return main(list(argv))
    except SystemExit as exit_:  # argparse exits on --help and on usage errors
        return exit_.code if isinstance(exit_.code, int) else 1
