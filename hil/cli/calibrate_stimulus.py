"""``hil calibrate-stimulus``: fit each channel's DAC-to-ADC gain and offset through the
loop (:mod:`hil.dut.pins.calibrate`) and write them as the bench config's
``stimulus.correction``, so ``--stimulus dac`` delivers scripted millivolts.

Exit 0 when every channel was fitted (the file is written), 1 when a channel is
refused (open, shorted, not linear: each named with its reason, nothing written),
2 on bad input (one line).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path
from typing import Any

import yaml

from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from hil.checks.bench import load_bench_params
from hil.sim.pins.analog import PinFault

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
            "Emulated: the chain of --stimulus dac (a real bench's read-back through the "
            "program is not built yet).", 78))
    p.add_argument("--vehicle", required=True, metavar="NAME|FILE",
                   help="the vehicle (its channels and adc_driver.ads1256)")
    p.add_argument("--bench-config", type=Path, default=None, metavar="FILE",
                   help="the bench config whose stimulus: section is measured (default: "
                   "the defaults)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE",
                   help="write the bench config with the fitted stimulus.correction here")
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


def _do_calibrate(args: argparse.Namespace) -> int:
    from hil.dut.pins.calibrate import calibrate_emulated

    vehicle = load_vehicle(args.vehicle)
    bench = load_bench_params(args.bench_config)
    faults = _faults(args.fault)
    unknown = [c for c in faults if c not in vehicle.channels]
    if unknown:
        print(f"hil calibrate-stimulus: error: --fault: {unknown[0]!r} is no channel of "
              f"vehicle {vehicle.name!r}", file=sys.stderr)
        return 2
    fits = calibrate_emulated(vehicle, bench.stimulus, str(args.vehicle), faults)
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
