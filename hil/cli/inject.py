"""``hil inject``: send a scenario's stimulus or a recording CSV to a running
program's injection port in wall-clock time (:mod:`hil.dut.inject_client`).

Exit 0 when every sample was sent, 130 when SIGINT/SIGTERM stopped it first
(the summary says how far it got), 1 when a datagram could not be sent, 2 on bad
input (one line, nothing sent).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path
from typing import Any

from firmware_bridge import argtypes
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.rt import StopRequest
from hil.dut.inject_client import (
    InjectStream,
    inject_address,
    recording_stream,
    scenario_stream,
    send_stream,
)
from hil.run.interruption import EXIT_INTERRUPTED

EPILOG = """examples (a program started with --adc inject, e.g. against hil drive-sim):
  hil inject scenarios/postures/forward.yaml
  hil inject session.csv --vehicle qolo --address 127.0.0.1:47110
"""


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "inject", help="send a scenario's stimulus or a recording CSV to a running program",
        description=textwrap.fill(
            "Send the ADC samples of a scenario (its rider, postures, thumbs, replay rows and "
            "sensor faults) or of a recording CSV (t_s and the vehicle's channels) to a "
            "running qolo-controller --adc inject, one datagram per sample, in wall-clock "
            "time from the first. Drive and bus faults, calibrating scenarios and "
            "closed-loop riders need the bench (hil run --dut process) and are refused.", 78),
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("source", type=Path, metavar="SCENARIO.yaml|RECORDING.csv",
                   help="a scenario file, or a recording CSV (then --vehicle is required)")
    p.add_argument("--vehicle", default=None, metavar="NAME|FILE",
                   help="the program's vehicle: its channels and ADC rate (a recording), "
                   "and its adc_driver.inject.address (default: the scenario's vehicle)")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="the program's injection port (default: the vehicle's "
                   "adc_driver.inject.address)")
    p.add_argument("--seed", type=argtypes.seed, default=None,
                   help="the rider model's seed (default: the scenario's)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_do_inject)


def _stream(args: argparse.Namespace) -> tuple[InjectStream, str]:
    src: Path = args.source
    if src.suffix.lower() in (".yaml", ".yml"):
        stream, vehicle = scenario_stream(src, args.seed)
        if args.vehicle is not None:
            vehicle = load_vehicle(args.vehicle)
            if tuple(vehicle.channels) != stream.channels:
                raise ConfigError("--vehicle", "channels", (
                    f"expected the scenario's channels {list(stream.channels)}, "
                    f"got {list(vehicle.channels)}"))
    elif src.suffix.lower() == ".csv":
        if args.vehicle is None:
            raise ConfigError(str(src), "", "a recording needs --vehicle (its channels "
                              "and ADC rate)")
        if args.seed is not None:
            raise ConfigError("--seed", "", "a recording has no rider model to seed")
        vehicle = load_vehicle(args.vehicle)
        stream = recording_stream(src, vehicle)
    else:
        raise ConfigError(str(src), "", "expected a scenario (.yaml) or a recording (.csv)")
    return stream, args.address or vehicle.adc_driver.inject.address


def _do_inject(args: argparse.Namespace) -> int:
    stream, addr_text = _stream(args)
    address = inject_address(addr_text, "--address" if args.address else
                             "adc_driver.inject.address")
    n = len(stream.t_ns)
    print(f"inject: {n} samples of {stream.source} ({stream.duration_s:.2f} s) to "
          f"{address[0]}:{address[1]}", file=sys.stderr)

    def progress(t_s: float, sent: int) -> None:
        if not args.quiet:
            print(f"inject: t = {t_s:.1f} s of {stream.duration_s:.1f} s, {sent} sent",
                  file=sys.stderr)

    stop = StopRequest()
    try:
        with stop.installed():
            summary = send_stream(stream, address, should_stop=lambda: stop.requested,
                                  progress=progress)
    except OSError as err:
        print(f"hil inject: error: {address[0]}:{address[1]}: cannot send ({err})",
              file=sys.stderr)
        return 1
    what = f"stopped by {stop.name}" if summary.interrupted else "done"
    print(f"inject: {what}: {summary.sent} sent, {summary.frozen} held back (stale sensor), "
          f"of {n} in {summary.elapsed_s:.2f} s; latest send {summary.late_max_s * 1e3:.2f} ms "
          "behind its time", file=sys.stderr)
    return EXIT_INTERRUPTED if summary.interrupted else 0


__all__ = ["add_subparser"]
