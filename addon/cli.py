# SPDX-License-Identifier: GPL-3.0-or-later
"""``python -m bumpkit`` and ``blender --command bumpkit``: one parser, subcommands by module.

Each module in ``COMMAND_MODULES`` defines ``add_command(subparsers)``, which adds its
subparser and sets ``run=`` (a function of the parsed arguments returning an exit status).
Bad input raises ``ValueError`` (or is refused by the parser); it is printed as one line and
the exit status is 2. A file that cannot be written or read (``OSError``) is one line too, with
exit status 1. Command modules import ``bpy`` only inside the commands that need it.
"""

import argparse
import importlib
import importlib.util
import re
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
# Commands of a checkout only (benches, README tables): blender_manifest.toml leaves them out of the zip.
DEVELOPMENT_COMMANDS = (".bench.command", ".docs")


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line (``--help`` shows the usage); subparsers inherit the class."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


# What argparse itself takes as a negative number; any other value that starts with "-" and a
# digit (such as "-1x2") it would take for an option.
_ARGPARSE_NUMBER = re.compile(r"-\d+|-\d*\.\d+")
_DASH_VALUE = re.compile(r"-\d")


def attach_dash_values(argv):
    """``--count -1x2`` → ``--count=-1x2``, so that the command's own check names the value."""
    argv = list(argv)
    joined = []
    i = 0
    while i < len(argv):
        token = argv[i]
        following = argv[i + 1] if i + 1 < len(argv) else ""
        if (token.startswith("--") and "=" not in token and token != "--" and _DASH_VALUE.match(following)
                and not _ARGPARSE_NUMBER.fullmatch(following)):
            joined.append(f"{token}={following}")
            i += 2
        else:
            joined.append(token)
            i += 1
    return joined


def build_parser():
    parser = OneLineParser(
        prog="bumpkit",
        description="Bumpkit: bump-mapping material generators for Blender, from the command line.")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name, __package__)
        except ModuleNotFoundError as error:
            missing = importlib.util.resolve_name(name, __package__)
            if name in DEVELOPMENT_COMMANDS and (missing == error.name or missing.startswith(f"{error.name}.")):
                continue  # the extension zip leaves the development commands out
            raise
        module.add_command(subparsers)
    return parser


def main(argv=None):
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(attach_dash_values(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.run(args) or 0)
    except ValueError as error:
        print(f"bumpkit {args.command_name}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # e.g. files.WriteError: "cannot write PATH: No space left on device"
        print(f"bumpkit {args.command_name}: error: {error}", file=sys.stderr)
        return 1


def blender_command(argv):
    """The handler of ``blender --command bumpkit ...`` (registered by the add-on)."""
    try:
        return main(list(argv))
    except SystemExit as exit_:  # argparse exits on --help and on usage errors
        return exit_.code if isinstance(exit_.code, int) else 1
