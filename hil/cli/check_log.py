"""``hil check-log``: put a captured CAN log through the always-on checks.

Exit 0 when every check that could run passed (and every expectation), 1 when
one failed, 2 on bad input (nothing written). Checks that need a signal the
capture does not carry are listed as not run, with the signal they need.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from firmware_bridge.config import load_vehicle_and_profile
from hil.capture.check import prepare_check, run_check
from hil.capture.status_frames import default_decoder
from hil.outputs.console import print_checks, print_summary
from hil.outputs.junit import write_junit_xml
from hil.outputs.outdir import add_output_arguments, claim_output_dir
from hil.outputs.report import write_report_json
from hil.run.suite import timestamp_dir


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "check-log",
        help="check a captured CAN log (BLF, ASC, candump .log) with the always-on checks",
        description="Decode a capture with the repository's DBC, rebuild the signals it can "
        "(commands, measured wheel speeds, drive states; the controller's state, gate and "
        "fault cause from its status frames where the status DBC exists), run every "
        "always-on check those signals allow plus optional expectations, and write "
        "report.json, junit.xml, signals.csv and trace.rrd as `hil run` does.",
    )
    p.add_argument("capture", type=Path, metavar="CAPTURE",
                   help="a CAN log python-can reads (.blf, .asc, .log candump -L, .trc, ...)")
    p.add_argument("--vehicle", required=True, metavar="NAME",
                   help="shipped vehicle name or vehicle file (node ids, geometry, limits)")
    p.add_argument("--profile", default=None, metavar="P",
                   help="rider profile (default: the vehicle's nominal one)")
    p.add_argument("--expect", type=Path, default=None, metavar="FILE",
                   help="a YAML file with `expect:` entries, as in a scenario")
    add_output_arguments(p)
    p.add_argument("--no-trace", action="store_true", help="do not write trace.rrd")
    p.set_defaults(func=_do_check_log)


def _do_check_log(args: argparse.Namespace) -> int:
    vehicle, profile = load_vehicle_and_profile(args.vehicle, args.profile)
    prep = prepare_check(args.capture, vehicle, profile, expect_path=args.expect,
                         status=default_decoder())
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    res = run_check(prep, out / prep.name, trace=not args.no_trace)
    meta = {"command": "check-log", "capture": str(args.capture), "vehicle": vehicle.name,
            "expect": None if args.expect is None else str(args.expect), "out": str(out),
            "status_dbc": res.metrics.get("status_dbc")}
    write_report_json(out / "report.json", [res], meta)
    write_junit_xml(out / "junit.xml", [res])
    print_checks(res)
    print_summary([res])
    print(f"outputs: {out}/ (report.json, junit.xml, {prep.name}/signals.csv"
          f"{'' if args.no_trace else ', trace.rrd'})")
    return 0 if res.suite_passed else 1
