"""``hil replay-log``: replay a flight recording through the current controller.

Exit 0 when the replay matches the recording tick by tick and every always-on check
that could run passed, 1 when it diverges or a check fails, 2 on bad input (a
missing, truncated-to-nothing, corrupt or foreign file; files of another run; a
vehicle or profile of another vehicle or rider): one line, nothing written.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from firmware_bridge.recorder.reader import open_recording
from hil.field.log_replay import recorded_config, replay_recording
from hil.outputs.outdir import add_force_argument, claim_output_dir


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "replay-log", help="replay a flight recording (MCAP) through the current controller",
        description="Feed a qolo-controller flight recording's inputs (ADC samples, received "
        "CAN frames, stop requests) through the current controller in simulated time at the "
        "recorded tick times, with the recorded vehicle file and profile, and compare its "
        "commands with the recorded ones tick by tick. Prints the first divergence (time, "
        "signal, recorded, now) and the always-on checks of the replayed run.")
    p.add_argument("files", type=Path, nargs="+", metavar="FILE.mcap",
                   help="the recording: the files of one run, first to last")
    p.add_argument("--vehicle", type=Path, default=None, metavar="FILE",
                   help="replay with this vehicle file (of the recorded vehicle) instead")
    p.add_argument("--profile", type=Path, default=None, metavar="FILE",
                   help="replay with this profile (of the recorded rider) instead")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="also write replay.json and the replayed signals.csv there")
    add_force_argument(p)
    p.set_defaults(func=_do_replay_log)


def _do_replay_log(args: argparse.Namespace) -> int:
    rec = open_recording(args.files)
    vehicle, profile = recorded_config(rec, args.vehicle, args.profile)
    out: Path | None = args.out
    if out is not None:
        claim_output_dir(out, force=args.force)
    report = replay_recording(rec, vehicle, profile,
                              signals_csv=None if out is None else out / "signals.csv")
    meta = rec.meta
    print(f"replayed {len(rec.paths)} file(s) of run {meta.get('session_id', '')[:8]} "
          f"({meta.get('program')}, vehicle {vehicle.name}, rider {profile.rider}): "
          f"{report.motion_ticks} motion and {report.intent_ticks} intent ticks, "
          f"{report.end_s:.3f} s")
    for note in report.notes:
        print(f"  note: {note}")
    if report.divergence is None:
        print("  commands: identical to the recording at every tick")
    else:
        print(f"  DIVERGES at {report.divergence} "
              f"({report.differing_ticks} ticks differ)")
    failed = [c for c in report.checks if c.failed]
    ran = [c for c in report.checks if c.verdict != "not_run"]
    print(f"  checks: {len(ran) - len(failed)} of {len(ran)} passed"
          + "".join(f"\n    FAIL {c.name}: {c.detail}" for c in failed))
    if out is not None:
        (out / "replay.json").write_text(json.dumps(
            {"files": [str(p) for p in rec.paths], "metadata": meta, **report.as_dict()},
            indent=2) + "\n", encoding="utf-8")
    return 0 if report.matches and not failed else 1
