"""The ``modsoccer`` command. Each subcommand lives in its own module, which registers itself
with ``add_parser(subparsers)``; bad input ends with one line on stderr and exit code 2.

A command imports only its own module: importing every command's (the simulator, the
experiments, scikit-learn and SciPy's statistics among them) would cost each process, every job
worker and test included, seconds of CPU before it does anything.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from modsoccer.errors import UsageError
from modsoccer.world import gl

# Each subcommand and the module that registers it, in the order `--help` lists them.
COMMANDS = {
    "rollout": "modsoccer.outputs.rollout",
    "train": "modsoccer.behaviours.training",
    "evaluate": "modsoccer.behaviours.evaluation",
    "reproduce": "modsoccer.experiments.reproduce",
    "sweep": "modsoccer.experiments.sweep",
    "calibrate": "modsoccer.experiments.calibrate",
    "sensitivity": "modsoccer.experiments.sensitivity",
    "bench": "modsoccer.experiments.bench",
    "gap": "modsoccer.experiments.reality_gap",
    "record": "modsoccer.outputs.recording",
    "mcap-recover": "modsoccer.outputs.recording",
    "video": "modsoccer.outputs.videos",
}
COMMAND_MODULES = tuple(dict.fromkeys(COMMANDS.values()))


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, never a usage block."""

    def error(self, message: str):  # noqa: D102
        raise UsageError(f"{self.prog}: {message}")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser: for a known ``command`` with only its module registered, else (``--help``,
    a mistyped name) with every subcommand.
    """
    parser = _Parser(prog="modsoccer", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers.required = True
    names = (COMMANDS[command],) if command in COMMANDS else COMMAND_MODULES
    try:
        modules = [importlib.import_module(name) for name in dict.fromkeys(names)]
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
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = build_parser(argv[0] if argv else None).parse_args(argv)
        return int(args.handler(args) or 0)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
