"""The ``modsoccer`` command. Each subcommand lives in its own module, which registers itself
with ``add_parser(subparsers)``; bad input ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from modsoccer.errors import UsageError
from modsoccer.world import gl

# Modules that provide a subcommand, in the order `--help` lists them.
COMMAND_MODULES = (
    "modsoccer.outputs.rollout",
    "modsoccer.behaviours.training",
    "modsoccer.behaviours.evaluation",
    "modsoccer.experiments.reproduce",
    "modsoccer.experiments.sweep",
    "modsoccer.experiments.calibrate",
    "modsoccer.experiments.sensitivity",
    "modsoccer.experiments.bench",
    "modsoccer.experiments.reality_gap",
    "modsoccer.outputs.recording",
    "modsoccer.outputs.videos",
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, never a usage block."""

    def error(self, message: str):  # noqa: D102
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The full parser, with every subcommand registered."""
    parser = _Parser(prog="modsoccer", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers.required = True
    try:
        modules = [importlib.import_module(name) for name in COMMAND_MODULES]
    except Exception:
        # The simulator reads MUJOCO_GL as it is imported, and fails on a backend it cannot
        # load: the problem the package recorded says what is wrong, in one line.
        gl.require_backend()
        raise
    for module in modules:
        module.add_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (2 for bad input)."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args) or 0)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
