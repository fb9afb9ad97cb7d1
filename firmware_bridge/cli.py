"""``qolo-controller``: the controller as the vehicle's program.

Example (vehicle computer, ODrives on can0)::

    qolo-controller --vehicle qolo --profile alice.yaml --adc ads1256 \\
        --interface socketcan --channel can0 --rt-priority 80 --cpu 1

Exit codes: 0 stopped on SIGINT/SIGTERM (controlled stop, zero velocity then
IDLE to both drives), 1 a drive did not come up (named in the log) or the bus /
the ADC device could not be opened, 2 bad input (a file, key or option, an ADC
address that cannot be used; one line on stderr, nothing sent on the bus), 130
a second signal during the controlled stop (zero velocity and IDLE sent at once).

``--adc`` names a source of :data:`firmware_bridge.adc.sources.ADC_SOURCES`
(``ads1256``, ``inject``, and any an installed package adds).

Logging: the standard ``logging`` module, one line per state transition, fault
(with its FaultKind), start-up step and interlock refusal; ``--log-format json``
writes one JSON object per line (journald, log shippers).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from firmware_bridge.calibrate_cli import main_calibrate
from firmware_bridge.errors import QoloError
from firmware_bridge.program import EXIT_BAD_INPUT
from firmware_bridge.program_cli import (
    PROG,
    JsonFormatter,
    Parser,
    add_program_options,
    fail,
    program_options,
    run_program,
    setup_logging,
)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG, description=__doc__,
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", required=True, help="vehicle name or YAML path")
    p.add_argument("--profile", required=True, help="the rider's calibration profile (YAML)")
    add_program_options(p)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Parse, load, open, run; returns the exit code (see the module docstring).
    ``qolo-controller calibrate ...`` is the guided calibration
    (:mod:`firmware_bridge.calibrate_cli`)."""
    words = list(sys.argv[1:] if argv is None else argv)
    if words[:1] == ["calibrate"]:
        return main_calibrate(words[1:])
    args = build_parser().parse_args(words)
    setup_logging(args.log_level, args.log_format)
    try:
        opts = program_options(args)
    except QoloError as err:
        return fail(err, EXIT_BAD_INPUT)
    return run_program(args, opts)


__all__ = ["JsonFormatter", "add_program_options", "build_parser", "fail", "main",
           "program_options", "run_program", "setup_logging"]
