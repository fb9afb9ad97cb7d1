"""``hil check-log``: put a captured CAN log through the always-on checks.

Exit 0 when every check that could run passed (and every expectation), 1 when
one failed, 2 on bad input (nothing written). Checks that need a signal the
capture does not carry are listed as not run, with the signal they need.

``--scenario FILE`` judges the capture as that scenario's run (a run's own
``can.blf``, in any mode): its injected faults, its expectations where the capture
has their signals, rows to its ``duration_s``; it then gives the run's verdict for
every check both can judge (:mod:`hil.capture.agreement`).

Example (a run, then its own log)::

    hil run scenarios/postures/forward.yaml --out runs/tour
    hil check-log runs/tour/forward/can.blf --scenario scenarios/postures/forward.yaml \
        --out runs/tour-capture
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from firmware_bridge import argtypes
from firmware_bridge.config import load_profile, load_vehicle_and_profile, nominal_profile_path
from firmware_bridge.errors import ConfigError
from hil.capture.check import prepare_check, run_check, scenario_vehicle
from hil.capture.status_frames import default_decoder
from hil.outputs.console import print_checks, print_summary
from hil.outputs.junit import write_junit_xml
from hil.outputs.outdir import add_output_arguments, claim_output_dir
from hil.outputs.report import write_report_json
from hil.run.suite import timestamp_dir
from hil.scenario.load import load_scenario


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "check-log", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Example (a run, then its own log):\n"
        "  hil run scenarios/postures/forward.yaml --out runs/tour\n"
        "  hil check-log runs/tour/forward/can.blf --scenario "
        "scenarios/postures/forward.yaml --out runs/tour-capture",
        help="check a captured CAN log (BLF, ASC, candump .log) with the always-on checks",
        description="Decode a capture with the repository's DBC, rebuild the signals it can "
        "(commands, measured wheel speeds, drive states; the controller's state, gate and "
        "fault cause from its status frames where the status DBC exists), run every "
        "always-on check those signals allow plus optional expectations, and write "
        "report.json, junit.xml, signals.csv and trace.rrd as `hil run` does.",
    )
    p.add_argument("capture", type=Path, metavar="CAPTURE",
                   help="a CAN log python-can reads (.blf, .asc, .log candump -L, .trc, ...)")
    p.add_argument("--vehicle", default=None, metavar="NAME",
                   help="shipped vehicle name or vehicle file (node ids, geometry, limits); "
                   "required unless --scenario gives it")
    p.add_argument("--scenario", type=Path, default=None, metavar="FILE",
                   help="judge the capture as this scenario's run: its faults, its "
                   "expectations where the capture has their signals, its duration")
    p.add_argument("--time-tolerance", type=argtypes.float_in(0.0, 1.0, "s", lo_open=False),
                   default=0.0, metavar="S",
                   help="how far apart one tick's frames may be timed (s, default 0: the "
                   "controller's own tick times, as in-process runs log them; a capture "
                   "timed on the wire, e.g. a --dut process run's: its "
                   "observation.delivery_tolerance_s, 0.004)")
    p.add_argument("--wall-clock", action="store_true",
                   help="the log is a wall-clock loop's own (hil bench's can.blf): a tick "
                   "the loop skipped is lateness (cycle.jitter), not a tick without "
                   "frames, and stops are timed on the ticks that ran")
    p.add_argument("--profile", default=None, metavar="P",
                   help="rider profile (default: the vehicle's nominal one)")
    p.add_argument("--expect", type=Path, default=None, metavar="FILE",
                   help="a YAML file with `expect:` entries, as in a scenario")
    add_output_arguments(p)
    p.add_argument("--no-trace", action="store_true", help="do not write trace.rrd")
    p.set_defaults(func=_do_check_log)


def _do_check_log(args: argparse.Namespace) -> int:
    scn = None if args.scenario is None else load_scenario(args.scenario)
    if args.vehicle is None and scn is None:
        raise ConfigError("--vehicle", "", "required (or --scenario, whose vehicle is used)")
    if args.vehicle is not None:
        vehicle, profile = load_vehicle_and_profile(args.vehicle, args.profile)
    else:
        assert scn is not None
        vehicle = scenario_vehicle(scn)
        profile = (load_profile(args.profile, vehicle) if args.profile is not None else
                   load_profile(nominal_profile_path(scn.resolved.vehicle_path), vehicle))
    prep = prepare_check(args.capture, vehicle, profile, expect_path=args.expect,
                         status=default_decoder(), scenario=scn,
                         time_tolerance_s=args.time_tolerance, wall_clock=args.wall_clock)
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    res = run_check(prep, out / prep.name, trace=not args.no_trace)
    meta = {"command": "check-log", "capture": str(args.capture), "vehicle": vehicle.name,
            "expect": None if args.expect is None else str(args.expect), "out": str(out),
            "scenario": None if args.scenario is None else str(args.scenario),
            "time_tolerance_s": args.time_tolerance, "wall_clock": args.wall_clock,
            "status_dbc": res.metrics.get("status_dbc")}
    write_report_json(out / "report.json", [res], meta)
    write_junit_xml(out / "junit.xml", [res])
    print_checks(res)
    print_summary([res])
    print(f"outputs: {out}/ (report.json, junit.xml, {prep.name}/signals.csv"
          f"{'' if args.no_trace else ', trace.rrd'})")
    return 0 if res.suite_passed else 1
