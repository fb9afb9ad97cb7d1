"""``hil drive-sim``: both simulated drives of a vehicle, in real time, on a CAN bus.

Typical use: ``hil drive-sim --interface udp_multicast --vehicle qolo`` (or
``--vehicle qolo_cia402 --protocol cia402``: two canopen LocalNode drives) in one
process and the controller on the same udp_multicast group in another. Runs
until Ctrl-C / SIGTERM (or ``--duration``), prints a one-line status every
``--status-period`` seconds and exits 0.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable, Collection
from types import FrameType
from typing import Any

import numpy as np
import pydantic
from can.interfaces.udp_multicast import UdpMulticastBus

from firmware_bridge import argtypes
from firmware_bridge.can.bus import check_bus, open_bus, parse_can_options
from firmware_bridge.clock import Clock, WallClock
from firmware_bridge.config import CanConfig, VehicleConfig, load_vehicle
from firmware_bridge.errors import ConfigError, QoloError
from firmware_bridge.yamlio import validation_error
from hil.sim.faults import FaultKind, validate_fault
from hil.sim.registry import SIM_PAIRS, sim_pair_class

#: python-can's own default group; IPv6 and IPv4 both work on loopback here
DEFAULT_UDP_GROUP = UdpMulticastBus.DEFAULT_GROUP_IPv6
#: busy-wait margin before each deadline when the vehicle file gives none (ns)


def run_realtime(tick: Callable[[int], None], rate_hz: int, clock: Clock, *,
                 should_stop: Callable[[], bool], duration_s: float | None = None,
                 status: Callable[[int], None] | None = None,
                 status_period_s: float = 1.0) -> int:
    """Call ``tick(t_ns)`` at ``rate_hz`` on ``clock`` (ns since start) until
    ``should_stop()`` or ``duration_s`` (s); ``status(t_ns)`` every
    ``status_period_s`` (s). Deadlines are exact (k·1e9 // rate_hz); after a
    stall of more than 10 periods the schedule resynchronises instead of
    bursting. Returns the number of ticks run."""
    period_ns = 1_000_000_000 // rate_hz
    start = base = clock.now_ns()
    end = None if duration_s is None else start + round(duration_s * 1e9)
    status_ns = round(status_period_s * 1e9)
    next_status = start + status_ns
    k = ticks = 0
    while not should_stop():
        deadline = base + (k * 1_000_000_000) // rate_hz
        if end is not None and deadline >= end:
            break
        clock.sleep_until(deadline)
        now = clock.now_ns()
        if now - deadline > 10 * period_ns:
            base, k = now, 0
        tick(now - start)
        k += 1
        ticks += 1
        if status is not None and now >= next_status:
            status(now - start)
            next_status = max(next_status + status_ns, now)
    return ticks


def parse_fault(text: str, kinds: Collection[str]) -> tuple[str, str, dict[str, Any]]:
    """``KIND[:key=value[,key=value]][@left|@right]`` → (side, kind, params), ``KIND``
    one of ``kinds`` (the protocol's: :meth:`hil.sim.base.SimPairABC.fault_kinds`).

    Values are int (``0x20`` too), float, or text.

    Raises:
        ConfigError: malformed.
    """
    side = "both"
    if "@" in text:
        text, side = text.rsplit("@", 1)
        if side not in ("left", "right"):
            raise ConfigError("--fault", side, "side must be left or right")
    kind, _, rest = text.partition(":")
    if kind not in kinds:
        raise ConfigError("--fault", kind, "one of " + ", ".join(sorted(kinds)))
    params: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError("--fault", item, "expected key=value")
        params[key] = _value(value)
    return side, kind, params


def parse_node_ids(text: str, vehicle: VehicleConfig) -> tuple[int, int]:
    """``--node-ids L,R``: two different node ids the vehicle's drive protocol accepts
    (validated by its ``drive:`` model, as the vehicle file's ``drive.node_ids``).

    Raises:
        ConfigError: not two integers, or ids the protocol refuses.
    """
    try:
        left, right = (int(x, 0) for x in text.split(","))
    except ValueError:
        raise ConfigError("--node-ids", text, "expected L,R (two integers)") from None
    drive = vehicle.drive
    try:
        type(drive).model_validate({**drive.model_dump(),
                                    "node_ids": {"left": left, "right": right}})
    except pydantic.ValidationError as err:
        why = "; ".join(e["msg"] for e in err.errors())
        raise ConfigError("--node-ids", text, f"not node ids of {drive.protocol}: {why}") from None
    return left, right


def _value(text: str) -> Any:
    for conv in (lambda s: int(s, 0), float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _do_drive_sim(args: argparse.Namespace) -> int:
    vehicle = load_vehicle(args.vehicle)
    if args.protocol is not None and args.protocol != vehicle.drive.protocol:
        raise ConfigError("--protocol", args.protocol, f"vehicle {vehicle.name} has drive.protocol "
                          f"{vehicle.drive.protocol}")
    node_ids = None if args.node_ids is None else parse_node_ids(args.node_ids, vehicle)
    channel = args.channel if args.channel is not None else (
        DEFAULT_UDP_GROUP if args.interface == "udp_multicast" else str(vehicle.can.channel))
    rate_hz = args.rate if args.rate is not None else vehicle.motion.rate_hz
    pair_class = sim_pair_class(vehicle.drive.protocol)
    faults = [parse_fault(f, pair_class.fault_kinds()) for f in args.fault]
    for _, kind, params in faults:   # the parameters too, before the bus is opened
        validate_fault(pair_class.DRIVE.FAULT_PARAMS, kind, params)
    try:
        can_cfg = CanConfig(interface=args.interface, channel=channel,
                            bitrate=args.bitrate if args.bitrate is not None
                            else vehicle.can.bitrate,
                            options=parse_can_options(args.can_option))
    except pydantic.ValidationError as err:
        raise validation_error("command line", err) from None
    check_bus(can_cfg, command_line=True)   # before anything is opened
    bus = open_bus(can_cfg)
    stop = {"flag": False}

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        pair = pair_class(bus, vehicle, rng=np.random.default_rng(args.seed),
                          tick_rate_hz=rate_hz, node_ids=node_ids)
        for side, kind, params in faults:
            pair.set_fault(kind, side, **params)
        print(f"drive-sim: {vehicle.name} nodes {pair.left.node_id},{pair.right.node_id} on "
              f"{args.interface}:{channel} at {rate_hz} Hz (Ctrl-C to stop)", flush=True)
        clock = WallClock(vehicle.motion.wall_spin_ns)
        run_realtime(pair.tick, rate_hz, clock, should_stop=lambda: stop["flag"],
                     duration_s=args.duration, status_period_s=args.status_period,
                     status=lambda t: print(pair.status_line(t), flush=True))
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        bus.shutdown()
    print("drive-sim: stopped", flush=True)
    return 0


def add_subparser(subparsers: Any) -> None:
    """Register ``drive-sim`` on the ``hil`` parser."""
    p = subparsers.add_parser(
        "drive-sim", help="run the vehicle's two simulated drives (ODrive or CiA 402) in real "
        "time on a CAN bus",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--interface", default="udp_multicast",
                   help="python-can interface (default udp_multicast)")
    p.add_argument("--channel", default=None,
                   help=f"channel / multicast group (udp_multicast default {DEFAULT_UDP_GROUP})")
    p.add_argument("--vehicle", default="qolo", help="shipped vehicle name or YAML path")
    p.add_argument("--protocol", choices=SIM_PAIRS.names(), default=None,
                   help="the drives' protocol (default: the vehicle's drive.protocol; must agree)")
    p.add_argument("--bitrate", type=argtypes.bitrate, default=None,
                   help="bit/s (default: vehicle file)")
    p.add_argument("--can-option", action="append", default=[], metavar="KEY=VALUE",
                   help="python-can interface option, e.g. port=51000 (repeatable)")
    p.add_argument("--node-ids", default=None, metavar="L,R",
                   help="node ids (default: vehicle drive.node_ids)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND[:k=v,..][@SIDE]",
                   help="inject a fault at start, a kind the vehicle's protocol takes: "
                   + ", ".join(FaultKind) + " (e.g. drop:p=0.1, error:axis_error=0x20@left); "
                   "repeatable")
    p.add_argument("--rate", type=argtypes.rate_hz, default=None,
                   help="tick rate, Hz (default motion rate)")
    p.add_argument("--seed", type=argtypes.seed, default=0,
                   help="rng seed for drop/corrupt faults")
    p.add_argument("--duration", type=argtypes.duration_s, default=None,
                   help="stop after this many s")
    p.add_argument("--status-period", type=argtypes.period_s, default=1.0,
                   help="status line period, s")
    p.set_defaults(func=_do_drive_sim)


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.cli.drive_sim drive-sim ...``: this subcommand alone, without the
    other ``hil`` subcommands (errors a user can cause: one line, exit 2)."""
    parser = argparse.ArgumentParser(prog="hil")
    add_subparser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except QoloError as err:
        print(f"hil {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
