"""``qolo-controller calibrate``: calibrate a rider on the vehicle, guided step by step.

Example (vehicle computer)::

    qolo-controller calibrate --vehicle qolo --adc ads1256 --out alice.yaml

The drives start, then are held IDLE (CALIBRATING) while the rider is led through
the neutral recording and the ten-segment sweep (log lines, the ``Qolo_Prompt``
frame, an optional LED or buzzer: docs/calibration.md). Algorithm 1 and its
validation then run on the recordings (kept beside the profile as
``alice.neutral.csv`` and ``alice.sweep.csv``), and ``alice.yaml`` is written
atomically, only when valid.

Exit codes: 0 profile written; 1 no profile (the calibration was invalid, the rider
stepped off, a sensor or link fault, interrupted by SIGINT/SIGTERM, the drives not
up in time, a device that cannot be opened: the log's last line says why); 2 bad
input (one line, nothing sent, nothing written); 130 a second signal.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from firmware_bridge.calibration_run import CalibrationRun
from firmware_bridge.errors import ConfigError, QoloError
from firmware_bridge.program import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from firmware_bridge.program_cli import (
    PROG,
    Parser,
    add_program_options,
    fail,
    log,
    program_options,
    run_program,
    setup_logging,
)
from firmware_bridge.prompt_gpio import PromptLight


def build_calibrate_parser() -> argparse.ArgumentParser:
    p = Parser(prog=f"{PROG} calibrate", description=__doc__,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", required=True, help="vehicle name or YAML path")
    p.add_argument("--out", required=True, type=Path, metavar="PROFILE.yaml",
                   help="the profile to write (only when the calibration is valid)")
    p.add_argument("--rider", default=None, help="rider name (default: the --out file stem)")
    p.add_argument("--profile", default=None,
                   help="the profile the controller runs with until calibrated (default: the "
                   "vehicle's nominal one; only its sensor-health limits matter while the "
                   "drives are held IDLE)")
    add_program_options(p)
    return p


def main_calibrate(argv: Sequence[str]) -> int:
    """``qolo-controller calibrate``: returns the exit code (see the module docstring)."""
    args = build_calibrate_parser().parse_args(list(argv))
    setup_logging(args.log_level, args.log_format)
    out: Path = args.out
    try:
        if out.is_dir() or not out.parent.is_dir():
            raise ConfigError(str(out), "--out", "must be a file in an existing folder")
        opts = program_options(args)
        cs = opts.vehicle.calibration_session
        light = PromptLight(cs.prompt_gpio) if cs.prompt_gpio is not None else None
    except QoloError as err:
        return fail(err, EXIT_BAD_INPUT)
    v = opts.vehicle
    every = max(1, v.status.period_ns * v.intent.rate_hz // 1_000_000_000)
    job = CalibrationRun(v, str(args.vehicle), out, args.rider or out.with_suffix("").name,
                         light=light, status_every=every)
    code = run_program(args, opts, job)
    if code not in (EXIT_OK, EXIT_FAILED):
        return code
    ok, text = job.finish(0)
    if ok:
        log.info("%s", text, extra={"fields": {"event": "calibration", "step": "written",
                                               "profile": str(out)}})
        return EXIT_OK
    log.error("%s", text, extra={"fields": {"event": "calibration", "step": "refused"}})
    return EXIT_FAILED


__all__ = ["build_calibrate_parser", "main_calibrate"]
