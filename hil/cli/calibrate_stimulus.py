"""``hil calibrate-stimulus``: fit each channel's DAC-to-ADC gain and offset through the
loop (:mod:`hil.dut.pins.calibrate`) and write them as the bench config's
``stimulus.correction``, so ``--stimulus dac`` delivers scripted millivolts.

Exit 0 when every channel was fitted (the file is written), 1 when a channel is
refused (open, shorted, not linear: each named with its reason, nothing written) or
the program's debug frames did not come (``--read-back program``), 2 on bad input
(one line; a DAC that cannot be opened).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path
from typing import Any

import yaml

from firmware_bridge import argtypes
from firmware_bridge.config import VehicleConfig, load_vehicle
from firmware_bridge.errors import ConfigError
from hil.checks.bench import load_bench_params
from hil.cli.bench import bench_can_config
from hil.dut.pins.calibrate import ChannelFit
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import StimulusParams

EXIT_REFUSED = 1
FAULTS = {"open": PinFault.OPEN, "short_ground": PinFault.SHORT_GROUND,
          "short_reference": PinFault.SHORT_REFERENCE}


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "calibrate-stimulus", help="fit the DAC-to-ADC gain and offset of every channel",
        description=textwrap.fill(
            "Step the bench's DAC through stimulus.calibration.levels_mv, read each channel "
            "through the vehicle's own ADS1256 driver, fit read = gain * dac + offset and "
            "write the bench config with stimulus.correction set (docs/hil-wiring.md). "
            "--read-back driver (default): the driver in this process on the emulated "
            "chain. --read-back program: the readings are the program's own ADC debug "
            "frames (the vehicle file's status.adc_debug_period_ns): without --interface "
            "the bench starts qolo-controller --adc ads1256 on the emulated chain with "
            "simulated drives; with --interface/--channel (a real bench) the program runs "
            "on the vehicle, the DAC is written through spidev and the bench listens on "
            "that bus.", 78))
    p.add_argument("--vehicle", required=True, metavar="NAME|FILE",
                   help="the vehicle (its channels and adc_driver.ads1256)")
    p.add_argument("--bench-config", type=Path, default=None, metavar="FILE",
                   help="the bench config whose stimulus: section is measured (default: "
                   "the defaults)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE",
                   help="write the bench config with the fitted stimulus.correction here")
    p.add_argument("--read-back", choices=["driver", "program"], default="driver",
                   help="where the readings come from (default driver: the ADS1256 driver "
                   "in this process; program: the program's ADC debug frames)")
    p.add_argument("--interface", default=None,
                   help="--read-back program on a real bench: the python-can interface the "
                   "program's bus is on (default: the bench starts the program, emulated)")
    p.add_argument("--channel", default=None, help="with --interface: the CAN channel")
    p.add_argument("--bitrate", type=argtypes.bitrate, default=None,
                   help="with --interface: bit/s (default: the vehicle file's can.bitrate)")
    p.add_argument("--can-option", action="append", default=[], metavar="KEY=VALUE",
                   help="with --interface: a python-can interface option, repeatable")
    p.add_argument("--fault", action="append", default=[], metavar="CHANNEL=KIND",
                   help="emulation: a pin fault on CHANNEL first (KIND: "
                   f"{', '.join(FAULTS)}), to see the refusal")
    p.set_defaults(func=_do_calibrate)


def _faults(items: list[str]) -> dict[str, PinFault]:
    """``--fault CHANNEL=KIND`` items.

    Raises:
        ConfigError: not CHANNEL=KIND with a known KIND.
    """
    out: dict[str, PinFault] = {}
    for item in items:
        ch, sep, kind = item.partition("=")
        if not sep or kind not in FAULTS:
            raise ConfigError("--fault", "", f"expected CHANNEL=KIND with KIND one of "
                              f"{', '.join(FAULTS)}, got {item!r}")
        out[ch] = FAULTS[kind]
    return out


def _fits(args: argparse.Namespace, vehicle: VehicleConfig, stimulus: StimulusParams,
          faults: dict[str, PinFault]) -> list[ChannelFit]:
    """The fits as ``--read-back`` and ``--interface`` ask.

    Raises:
        ConfigError: an option that does not go with the others, a vehicle without debug
            frames (``--read-back program``), a bad bus option.
        DacError: the DAC cannot be opened (a real bench).
        ReadbackError: the program's debug frames did not come.
    """
    from hil.dut.pins.calibrate import calibrate_emulated
    from hil.dut.pins.readback import calibrate_program_emulated, calibrate_program_external

    file = str(args.vehicle)
    if args.interface is None:
        for flag, given in (("--channel", args.channel), ("--can-option", args.can_option),
                            ("--bitrate", args.bitrate)):
            if given:
                raise ConfigError(flag, "", "only with --interface (a real bench)")
        if args.read_back == "driver":
            return calibrate_emulated(vehicle, stimulus, file, faults)
        return calibrate_program_emulated(vehicle, stimulus, file, faults)
    if args.read_back != "program":
        raise ConfigError("--interface", "", "only with --read-back program (a real bench "
                          "reads what the program read)")
    if faults:
        raise ConfigError("--fault", "", "emulation only (not with --interface: a real "
                          "bench's faults are wired, not set)")
    cfg = bench_can_config(args, vehicle.can.bitrate)
    return calibrate_program_external(vehicle, stimulus, file, cfg)


def _do_calibrate(args: argparse.Namespace) -> int:
    from hil.dut.pins.readback import ReadbackError

    vehicle = load_vehicle(args.vehicle)
    bench = load_bench_params(args.bench_config)
    faults = _faults(args.fault)
    unknown = [c for c in faults if c not in vehicle.channels]
    if unknown:
        print(f"hil calibrate-stimulus: error: --fault: {unknown[0]!r} is no channel of "
              f"vehicle {vehicle.name!r}", file=sys.stderr)
        return 2
    try:
        fits = _fits(args, vehicle, bench.stimulus, faults)
    except ReadbackError as err:
        print(f"hil {err}", file=sys.stderr)
        return EXIT_REFUSED
    for f in fits:
        verdict = f"refused: {f.refused}" if f.refused else "ok"
        print(f"{f.channel:12s} gain {f.gain:8.5f}  offset {f.offset_mv:9.3f} mV  "
              f"residual {f.max_residual_mv:7.3f} mV  {verdict}")
    refused = [f for f in fits if f.refused]
    if refused:
        print(f"hil calibrate-stimulus: {len(refused)} channel(s) refused "
              f"({', '.join(f.channel for f in refused)}); {args.out} not written",
              file=sys.stderr)
        return EXIT_REFUSED
    stim = bench.stimulus.model_copy(update={"correction": {f.channel: f.correction
                                                           for f in fits}})
    out = bench.model_copy(update={"stimulus": stim})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(yaml.safe_dump(out.model_dump(mode="json"), sort_keys=False),
                        encoding="utf-8")
    print(f"wrote {args.out} (stimulus.correction for {len(fits)} channels)")
    return 0
