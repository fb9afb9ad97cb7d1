"""What every ``qolo-controller`` command shares: the program's options, logging, the
options' loading and the run (:func:`run_program`), and the one-line failure.

``firmware_bridge.cli`` (the drive program) and ``firmware_bridge.calibrate_cli``
(``qolo-controller calibrate``) both build on it; it imports neither.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

import pydantic

from firmware_bridge import argtypes
from firmware_bridge.adc import AdcOptions
from firmware_bridge.adc.sources import ADC_SOURCES, open_adc
from firmware_bridge.bounds import MAX_BITRATE
from firmware_bridge.can.bus import check_bus, parse_can_options
from firmware_bridge.clock import WallClock
from firmware_bridge.config import CanConfig, load_profile, resolve_vehicle_path
from firmware_bridge.errors import AdcAddressError, AdcError, CanLinkError, ConfigError
from firmware_bridge.program import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    Program,
    ProgramHooks,
    ProgramOptions,
)
from firmware_bridge.yamlio import load_model, validation_error

PROG = "qolo-controller"
log = logging.getLogger("qolo.controller")


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2 (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{PROG}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def add_program_options(p: argparse.ArgumentParser) -> None:
    """The options of every run of the program (ADC, bus, real time, logging, recorder)."""
    p.add_argument("--adc", required=True, choices=ADC_SOURCES.names(),
                   help="ADC source: ads1256 (the board's ADS1256), inject (the HIL "
                   "injection port), or one an installed package adds")
    p.add_argument("--adc-address", default=None, metavar="HOST:PORT",
                   help="injection port address (default: adc_driver.inject.address)")
    p.add_argument("--adc-allow-remote", action="store_true",
                   help="the injection port may bind an address that is not loopback "
                   "(then only HMAC-authenticated datagrams; default: "
                   "adc_driver.inject.allow_remote)")
    p.add_argument("--adc-key-file", default=None, metavar="FILE",
                   help="HMAC-SHA256 key of the injection port, a file of mode 0600 "
                   "(default: adc_driver.inject.key_file)")
    p.add_argument("--interface", default=None,
                   help="python-can interface (default: the vehicle file's can.interface)")
    p.add_argument("--channel", default=None, help="CAN channel (default: can.channel)")
    p.add_argument("--bitrate", type=argtypes.bitrate, default=None,
                   help=f"bit/s, 1..{MAX_BITRATE} (default: can.bitrate)")
    p.add_argument("--can-option", action="append", default=[], metavar="KEY=VALUE",
                   help="python-can interface option (validated), repeatable")
    p.add_argument("--rt-priority", type=argtypes.rt_priority, default=None, metavar="N",
                   help="SCHED_FIFO priority N (1..99), where permitted")
    p.add_argument("--cpu", type=argtypes.cpu, default=None, metavar="N",
                   help="pin to CPU N (0..CPUs - 1)")
    p.add_argument("--log-level", default="INFO",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="default INFO")
    p.add_argument("--log-format", default="text", choices=["text", "json"],
                   help="text (default) or one JSON object per line")
    p.add_argument("--record-dir", default=None, metavar="DIR",
                   help="where the flight recorder writes (default: recorder.directory)")
    p.add_argument("--no-record", action="store_true",
                   help="no flight recording (default: recorder.enabled)")


class JsonFormatter(logging.Formatter):
    """One JSON object per record: time, level, logger, message and the record's
    ``fields`` (passed as ``extra={"fields": {...}}``)."""

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname, "logger": record.name, "message": record.getMessage()}
        fields = getattr(record, "fields", None)
        if isinstance(fields, dict):
            out.update(fields)
        for k, v in out.items():  # strict JSON: no NaN/Infinity tokens
            if isinstance(v, float) and not math.isfinite(v):
                out[k] = None
        return json.dumps(out, default=str)


def setup_logging(level: str, fmt: str) -> None:
    """Log to stderr (journald picks it up) in text or JSON."""
    handler = logging.StreamHandler(sys.stderr)
    if fmt == "json":
        handler.setFormatter(JsonFormatter())
    else:
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level)


def program_options(args: argparse.Namespace) -> ProgramOptions:
    """The validated options of one start (``args.profile`` None: the vehicle's nominal).

    Raises:
        ConfigError: a bad file, key or option (exit 2).
    """
    from firmware_bridge.config import VehicleConfig

    vpath = resolve_vehicle_path(args.vehicle)
    vehicle = load_model(vpath, VehicleConfig)
    if args.profile is None:
        args.profile = str((vpath.parent / vehicle.nominal_profile).resolve())
    profile = load_profile(args.profile, vehicle)
    can = vehicle.can
    if args.adc != "inject":
        for flag, given in (("--adc-allow-remote", args.adc_allow_remote),
                            ("--adc-key-file", args.adc_key_file is not None)):
            if given:
                raise ConfigError(flag, "", f"only with --adc inject (--adc {args.adc} "
                                  "opens no injection port)")
    if args.adc_address is not None:
        from firmware_bridge.config import split_host_port

        try:
            split_host_port(args.adc_address)
        except ValueError as err:
            raise ConfigError("--adc-address", "", str(err)) from None
    cli_options = parse_can_options(args.can_option)
    try:
        can_cfg = CanConfig(interface=args.interface or can.interface,
                            channel=args.channel if args.channel is not None else can.channel,
                            bitrate=args.bitrate if args.bitrate is not None else can.bitrate,
                            options={**can.options, **cli_options})
    except pydantic.ValidationError as err:
        raise validation_error("command line", err) from None
    # the options' names, before the ADC or the bus is opened (open_bus checks again)
    check_bus(can_cfg.model_copy(update={"options": cli_options}), command_line=True)
    check_bus(can_cfg)
    log.info("start-up: vehicle %s (%s), profile %s", vehicle.name, vpath, args.profile,
             extra={"fields": {"event": "startup", "step": "config", "vehicle": str(vpath)}})
    return ProgramOptions(vehicle=vehicle, profile=profile, profile_path=str(args.profile),
                          can_cfg=can_cfg, rt_priority=args.rt_priority, cpu=args.cpu,
                          vehicle_text=_text(vpath), profile_text=_text(Path(args.profile)),
                          record=not args.no_record, record_dir=args.record_dir)


def _text(path: Path) -> str:
    """A file's text as read (it was just validated: readable and small)."""
    return path.read_text(encoding="utf-8")


def run_program(args: argparse.Namespace, opts: ProgramOptions,
                hooks: ProgramHooks | None = None) -> int:
    """Open the ADC and run the program (with ``hooks``: a job inside its loop)."""
    clock = WallClock(opts.vehicle.motion.wall_spin_ns)
    try:
        adc = open_adc(args.adc, AdcOptions(opts.vehicle, str(args.vehicle), clock,
                                            args.adc_address, args.adc_allow_remote,
                                            args.adc_key_file))
    except (ConfigError, AdcAddressError) as err:
        return fail(err, EXIT_BAD_INPUT)
    except AdcError as err:
        return fail(err, EXIT_FAILED)
    log.info("start-up: ADC %s on %s", args.adc, adc.origin,
             extra={"fields": {"event": "startup", "step": "adc", "adc": args.adc,
                               "origin": adc.origin}})
    with adc:
        try:
            return Program(opts, adc, clock, hooks=hooks).run()
        except KeyboardInterrupt:
            return EXIT_INTERRUPTED
        except ConfigError as err:
            return fail(err, EXIT_BAD_INPUT)
        except CanLinkError as err:
            return fail(err, EXIT_FAILED)


def fail(err: Exception, code: int) -> int:
    """Log ``err`` (one line) and return ``code``."""
    log.error("%s", err, extra={"fields": {"event": "exit", "code": code}})
    sys.stderr.flush()
    return code


__all__ = ["PROG", "JsonFormatter", "Parser", "add_program_options", "fail", "log",
           "program_options", "run_program", "setup_logging"]
