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

from firmware_bridge.errors import QoloError

#: subcommand modules, in the order ``--help`` lists them
SUBCOMMANDS = ["run", "calibrate", "schema", "drive_sim", "bench", "view", "study"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hil",
        description="qolo-hil: torso-controlled vehicle controller and its CAN HIL bench.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"hil.cli.{name}").add_subparser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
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
