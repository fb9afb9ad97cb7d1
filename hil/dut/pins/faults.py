"""A scenario's faults at the ADC's pins (``--stimulus dac``): their timeline on the
chain (:func:`pin_steps`), the typed cause each must end in, and the check that it
did (:func:`pin_stop_checks`, ``pins.stop.<kind>``).

What stops the vehicle for each (docs/hil-wiring.md):

- ``pin_open``: the wiring's pull-up takes the input to the rail: ``sensor_saturated``
  once it passes ``adc.saturation_value`` (the pull-up's time constant);
- ``pin_short_reference``: the input at the rail: ``sensor_saturated`` at the next scan;
- ``pin_short_ground``: the input at 0 V reads the ADC's noise around 0, below
  ``adc.min_value`` = 0 on about every other scan: ``sensor_out_of_range``
  (:data:`GROUND_SCANS` scans allowed: a miss chance of 2^-10);
- ``adc_drdy_stuck``: no scan completes, no sample: ``sensor_stale`` after
  ``safety.stale_sample_s``;
- ``dac_frozen``: the program cannot tell held outputs from a still rider; the bench's
  stimulus watchdog (:meth:`hil.dut.pins.chain.DacChain.watchdog`) sees the ADC off what
  it wrote and stops the program (SIGTERM): ``stop_requested``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

from firmware_bridge.config import VehicleConfig
from firmware_bridge.faults import FaultKind
from hil.dut.pins.chain import DacChain
from hil.record.results import CheckResult
from hil.record.signals import Event
from hil.scenario import faults as sf
from hil.scenario import schema as sc
from hil.sim.faults import FaultStep
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import StimulusParams

#: each fault kind -> the typed cause the program must latch
EXPECTED_CAUSE = {"pin_open": FaultKind.SENSOR_SATURATED,
                  "pin_short_reference": FaultKind.SENSOR_SATURATED,
                  "pin_short_ground": FaultKind.SENSOR_OUT_OF_RANGE,
                  "adc_drdy_stuck": FaultKind.SENSOR_STALE,
                  "dac_frozen": FaultKind.STOP_REQUESTED}
_PIN = {"pin_open": PinFault.OPEN, "pin_short_ground": PinFault.SHORT_GROUND,
        "pin_short_reference": PinFault.SHORT_REFERENCE}
Action = Callable[[], None]
#: scans a grounded input may read at or above 0 before the check gives up (2^-10)
GROUND_SCANS = 10


def _actions(f: sf.Fault, chain: DacChain) -> tuple[str, Action, Action] | None:
    """(label, inject, clear) of a pin fault on ``chain``; None for another fault."""
    if isinstance(f, sf.PinChannelFault):
        ch = f.channel
        return (f"{f.kind} ({ch})", partial(chain.pin_fault, ch, _PIN[f.kind]),
                partial(chain.pin_fault, ch, PinFault.NONE))
    if isinstance(f, sf.DacFrozen):
        return f.kind, partial(chain.dac_frozen, True), partial(chain.dac_frozen, False)
    if isinstance(f, sf.AdcDrdyStuck):
        return f.kind, partial(chain.drdy_stuck, True), partial(chain.drdy_stuck, False)
    return None


def pin_steps(scn: sc.Scenario, chain: DacChain) -> list[FaultStep]:
    """The injections (and clearings, at ``until_s``) of ``scn``'s pin faults."""
    steps: list[FaultStep] = []
    for f in scn.faults:
        acts = _actions(f, chain)
        if acts is None:
            continue
        label, on, off = acts
        steps.append(FaultStep(f.t_s, f"{label} injected", on))
        if f.until_s is not None:
            steps.append(FaultStep(f.until_s, f"{label} cleared", off))
    return sorted(steps, key=lambda s: s.t_s)


def latch_bound_s(kind: str, vehicle: VehicleConfig, params: StimulusParams,
                  tolerance_s: float) -> float:
    """How soon (s) after the injection the program must latch ``kind``'s cause: the
    electrical time (module docstring), one scan, an intent step and a motion tick, and
    the observation's ``tolerance_s``."""
    scan_s = 1.0 / vehicle.intent.rate_hz
    base = scan_s + 1.0 / vehicle.intent.rate_hz + 1.0 / vehicle.motion.rate_hz + tolerance_s
    a = params.analog
    if kind == "pin_open":
        margin = a.rail_mv - vehicle.adc.saturation_value
        return base + a.open_tau_s * math.log(a.rail_mv / margin)
    if kind == "pin_short_ground":
        return base + GROUND_SCANS * scan_s
    if kind == "adc_drdy_stuck":
        return base + vehicle.safety.stale_sample_s
    return base   # a short to the rail, or dac_frozen (counted from the watchdog's stop)


def pin_stop_checks(scn: sc.Scenario, events: list[Event], vehicle: VehicleConfig,
                    params: StimulusParams, tolerance_s: float,
                    watchdog_t_s: float | None) -> list[CheckResult]:
    """``pins.stop.<kind>`` per pin fault of ``scn``: the first transition to FAULT after
    the injection (after the watchdog's stop for ``dac_frozen``) carries the expected
    typed cause, within :func:`latch_bound_s`."""
    out: list[CheckResult] = []
    for f in scn.faults:
        if not isinstance(f, sf.PIN_FAULTS):
            continue
        name = f"pins.stop.{f.kind}"
        want = EXPECTED_CAUSE[f.kind]
        start = f.t_s
        if isinstance(f, sf.DacFrozen):
            if watchdog_t_s is None:
                out.append(CheckResult(name, "fail", "the stimulus watchdog never saw the "
                                       "frozen DAC", f.t_s))
                continue
            start = watchdog_t_s
        bound = latch_bound_s(f.kind, vehicle, params, tolerance_s)
        ev = next((e for e in events if e.fault is not None and e.t_s >= start), None)
        if ev is None or ev.fault is None:
            out.append(CheckResult(name, "fail", f"no fault latched after {f.kind} at "
                                   f"t = {start:.4f} s (expected {want.name.lower()})",
                                   start, None, bound))
            continue
        lat = ev.t_s - start
        got = ev.fault.kind
        ok = got == want and lat <= bound
        out.append(CheckResult(name, "pass" if ok else "fail", (
            f"{f.kind} at t = {start:.4f} s: latched {got.name.lower()} {lat:.4f} s later "
            f"(expected {want.name.lower()} within {bound:.4f} s)"), start, lat, bound))
    return out


__all__ = ["EXPECTED_CAUSE", "GROUND_SCANS", "latch_bound_s", "pin_steps", "pin_stop_checks"]
