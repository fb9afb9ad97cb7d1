"""``hil export RUN --mcap``: a bench run in the flight recorder's schemas.

``RUN`` is one scenario's output folder of ``hil run`` or ``hil bench`` (its
``signals.csv``, its CAN log, the suite's ``report.json`` one folder up naming the
scenario). Writes ``RUN/run.mcap`` (or ``--out``): the same ROS 2 topics as a
vehicle's flight recording, to open beside one in Foxglove; the run's Rerun trace
(``trace.rrd``) stays its default view. Exit 2 on bad input, nothing written.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from firmware_bridge.config import load_profile, load_vehicle
from firmware_bridge.errors import ConfigError
from hil.outputs.mcap_export import export_run_mcap
from hil.record.signals import Signals
from hil.scenario.load import load_scenario

#: profiles a run folder may hold (a calibrating scenario's, process mode's), in order
RUN_PROFILES = ("profile.yaml", "dut_profile.yaml")


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "export", help="export a bench run as MCAP (the flight recorder's ROS 2 schemas)",
        description="Write a run's signals and CAN frames as an MCAP file in the flight "
        "recorder's topics and ROS 2 types (geometry_msgs/Twist, nav_msgs/Odometry, "
        "can_msgs/Frame, qolo_msgs), so bench and field recordings open side by side.")
    p.add_argument("run", type=Path, metavar="RUN",
                   help="a scenario's output folder (signals.csv, its CAN log)")
    p.add_argument("--mcap", action="store_true", required=True,
                   help="export as MCAP (the one format so far)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.mcap",
                   help="the file to write (default RUN/run.mcap)")
    p.set_defaults(func=_do_export)


def _scenario_file(run: Path) -> Path:
    report = run.parent / "report.json"
    try:
        doc = json.loads(report.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ConfigError(str(report), "", f"cannot read the suite's report of {run} "
                          f"({err})") from None
    for s in doc.get("scenarios", []):
        outs = s.get("outputs") or {}
        if Path(outs.get("signals", "")).parent.resolve() == run.resolve():
            return Path(s["file"])
    raise ConfigError(str(report), "scenarios", f"no scenario wrote into {run}")


def _do_export(args: argparse.Namespace) -> int:
    run: Path = args.run
    csv = run / "signals.csv"
    if not csv.is_file():
        raise ConfigError(str(run), "", "not a run folder (no signals.csv)")
    scn = load_scenario(_scenario_file(run))
    res = scn.resolved
    vehicle = load_vehicle(res.vehicle_path)
    ppath = next((run / n for n in RUN_PROFILES if (run / n).is_file()), res.profile_path)
    if ppath is None:
        raise ConfigError(str(run), "profile", "no profile of the run found")
    profile = load_profile(ppath, vehicle)
    signals = Signals.read_csv(csv)
    can_log = next((p for p in sorted(run.glob("can.*"))), None)
    out: Path = args.out or run / "run.mcap"
    if out.is_dir() or not out.parent.is_dir():
        raise ConfigError(str(out), "--out", "must be a file in an existing folder")
    try:
        n = export_run_mcap(signals, vehicle, res.vehicle_path.read_text(encoding="utf-8"),
                            profile, Path(ppath).read_text(encoding="utf-8"), out,
                            can_log=can_log, source=str(run))
    except OSError as err:
        raise ConfigError(str(out), "", f"cannot write ({err})") from err
    print(f"exported {run} -> {out} ({n} messages)")
    return 0
