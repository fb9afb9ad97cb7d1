"""``hil``: the qolo-hil command line.

Each subcommand lives in its own module ``hil.cli.<name>`` exposing
``add_subparser(subparsers)`` (which sets ``func``). Errors a user can cause
(:class:`~firmware_bridge.errors.QoloError`) print one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from firmware_bridge.errors import QoloError

#: subcommand modules, in the order ``--help`` lists them
SUBCOMMANDS = ["run", "fuzz", "sweep", "calibrate", "schema", "drive_sim", "bench", "inject",
               "view", "check_log", "study", "replay_log", "export", "scenario_from_log",
               "calibrate_stimulus"]


class OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (``hil run: error: ...``, exit 2), not a usage
    block: the project's rule for every refusal. ``--help`` still shows the usage."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def _wanted(argv: Sequence[str] | None) -> list[str]:
    """The subcommand modules to import for ``argv``: only the one it names (a
    command's start-up then skips the others' imports, e.g. the Rerun SDK for
    ``hil drive-sim``), every one for ``--help``, no command or an unknown one."""
    words = sys.argv[1:] if argv is None else list(argv)
    first = next((w for w in words if not w.startswith("-")), None)
    if first is None or words.index(first) != 0:
        return SUBCOMMANDS
    name = first.replace("-", "_")
    return [name] if name in SUBCOMMANDS else SUBCOMMANDS


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``hil`` parser with the subcommands ``argv`` needs (all when None is
    given and the process has no arguments, or for ``--help``)."""
    parser = OneLineParser(
        prog="hil",
        description="qolo-hil: torso-controlled vehicle controller and its CAN HIL bench.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name in _wanted(argv):
        importlib.import_module(f"hil.cli.{name}").add_subparser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except QoloError as err:
        print(f"hil {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
