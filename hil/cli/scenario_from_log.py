"""``hil scenario-from-log``: a flight recording (or a window of it) as a scenario.

Writes ``NAME.yaml`` with its ``replay:`` CSV, the recorded vehicle file and profile
(``vehicles/``, ``profiles/``) and the recorded commands as ``NAME.golden.npz`` into
``--out``; ``hil run DIR/NAME.yaml`` then replays it on the simulated drives and the
golden check compares its commands with the recorded ones. Exit 2 on bad input (a bad
file, a window outside the recording, a recording simulated time cannot reproduce):
one line, nothing written.
"""

from __future__ import annotations

import argparse
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from firmware_bridge.errors import ConfigError
from firmware_bridge.recorder.reader import open_recording
from hil.field.log_replay import recorded_config
from hil.field.log_scenario import make_scenario
from hil.outputs.outdir import add_force_argument, check_output_dir, claim_output_dir


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "scenario-from-log", help="turn a flight recording into a regression scenario",
        description="Make a scenario of a qolo-controller flight recording: the raw ADC "
        "samples the controller read as its replay CSV, the recorded vehicle file and "
        "profile, and the commands it sent as the golden reference.")
    p.add_argument("files", type=Path, nargs="+", metavar="FILE.mcap",
                   help="the recording: the files of one run, first to last")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="the folder to write the scenario into")
    p.add_argument("--name", default=None,
                   help="the scenario's file name (default: from the run's id)")
    p.add_argument("--from-s", type=float, default=None, metavar="S",
                   help="window start, s of run time (the scenario starts at the last "
                   "power-up or reset at or before it)")
    p.add_argument("--until-s", type=float, default=None, metavar="S",
                   help="window end, s of run time (default: the recording's end)")
    add_force_argument(p)
    p.set_defaults(func=_do_scenario_from_log)


def _do_scenario_from_log(args: argparse.Namespace) -> int:
    rec = open_recording(args.files)
    vehicle, profile = recorded_config(rec)
    name = args.name or f"log_{rec.meta.get('session_id', 'run')[:8]}"
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ConfigError("--name", "", f"expected a file name (letters, digits, _ . -), "
                          f"got {name!r}")
    out: Path = args.out
    check_output_dir(out, force=args.force)
    # made in a folder of its own first: a refusal leaves --out as it was (or absent)
    with tempfile.TemporaryDirectory(prefix="qolo-scenario-") as tmp:
        made = make_scenario(rec, vehicle, profile, Path(tmp), name, from_s=args.from_s,
                             until_s=args.until_s)
        claim_output_dir(out, force=args.force)
        for p in sorted(Path(tmp).rglob("*")):
            if p.is_file():
                dst = out / p.relative_to(tmp)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(p, dst)
    print(f"scenario {out / made.scenario.name}: {made.start_s:.3f} s to {made.end_s:.3f} s "
          f"of the recording; simulated drives' closed_loop_delay_s {made.delay_s:g} "
          f"(start-up shifted by {made.shift_ticks} motion ticks)")
    print(f"run it: hil run {out / made.scenario.name}")
    return 0
