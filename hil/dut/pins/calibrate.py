"""``hil calibrate-stimulus``: the DAC-to-ADC transfer of every channel measured through
the loop, a gain and an offset fitted, refused with the reason for a channel that is
open, shorted or not linear.

The DAC is stepped through ``stimulus.calibration.levels_mv`` (every channel at once);
after ``settle_s`` the vehicle's own ADS1256 driver (:class:`firmware_bridge.adc.ads1256.Ads1256Adc`)
scans ``scans_per_level`` times and the median of each channel is its reading (a scan
the driver got wrong, its thread preempted between WAKEUP and RDATA, is one outlier). A least
squares line ``read = gain · dac + offset`` (``dac``: the DAC's ideal output of the code
written) gives the channel's :class:`~hil.sim.pins.config.Correction`; the bench then
writes the code of ``(scripted − offset) / gain``, so scripted millivolts arrive as
scripted millivolts.

Emulated (:func:`calibrate_emulated`): the chain of ``--stimulus dac`` with the driver in
this process on the chip model (no program, no CAN). Through the program, as a real bench
must (the readings from its ADC debug frames): :mod:`hil.dut.pins.readback`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from firmware_bridge.adc.ads1256 import Ads1256Adc
from firmware_bridge.config import VehicleConfig
from hil.dut.pins.chain import DacChain
from hil.sim.pins.ads1256 import Value
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import CalibrationParams, Correction, StimulusParams
from hil.sim.pins.device import PinsDevice, ShimConfig
from hil.sim.pins.shim.gpiod import LineRequest
from hil.sim.pins.shim.spidev import SpiDev

#: a fitted gain outside this is no working channel (a short or an open input)
GAIN_RANGE = (0.5, 1.5)


@dataclass(frozen=True)
class ChannelFit:
    """One channel's measurement: the levels (ideal DAC output mV), the readings (mV),
    the fit, and why it is refused (None: accepted)."""

    channel: str
    dac_mv: tuple[float, ...]
    read_mv: tuple[float, ...]
    gain: float
    offset_mv: float
    max_residual_mv: float
    refused: str | None

    @property
    def correction(self) -> Correction:
        """The stimulus correction of an accepted channel."""
        return Correction(gain=self.gain, offset_mv=self.offset_mv)


def fit_channel(channel: str, dac_mv: Sequence[float], read_mv: Sequence[float],
                cal: CalibrationParams, rail_mv: float) -> ChannelFit:
    """The line through one channel's readings and the verdict on it (module docstring)."""
    x, y = np.asarray(dac_mv, dtype=np.float64), np.asarray(read_mv, dtype=np.float64)
    gain, offset = (float(v) for v in np.polyfit(x, y, 1))
    resid = float(np.max(np.abs(y - (gain * x + offset))))
    why = None
    if np.all(y >= rail_mv - cal.rail_margin_mv):
        why = f"reads the rail ({y.min():.0f} mV or more) at every level: open or shorted to the reference"
    elif np.all(y <= cal.rail_margin_mv):
        why = f"reads {y.max():.1f} mV or less at every level: shorted to ground"
    elif not GAIN_RANGE[0] <= gain <= GAIN_RANGE[1]:
        why = (f"gain {gain:.3f} outside {GAIN_RANGE[0]}..{GAIN_RANGE[1]}: not the DAC's "
               "output (a short or an open input)")
    elif resid > cal.max_residual_mv:
        k = int(np.argmax(np.abs(y - (gain * x + offset))))
        why = (f"not linear: {resid:.1f} mV off the fitted line at {x[k]:.0f} mV "
               f"(at most {cal.max_residual_mv:g} mV)")
    return ChannelFit(channel, tuple(x.tolist()), tuple(y.tolist()), gain, offset, resid, why)


def measure(write_mv: Callable[[float], list[float]], scan: Callable[[], Sequence[float]],
            channels: Sequence[str], cal: CalibrationParams, rail_mv: float, *,
            settle: bool = True) -> list[ChannelFit]:
    """Step every channel through the levels (``write_mv(level)`` sets the DAC and returns
    each channel's ideal output, mV), wait ``settle_s`` (``settle``; False: ``write_mv``
    waits itself), take the median of ``scans_per_level`` scans (``scan()``: one
    sample, mV, in ``channels`` order), fit each channel."""
    dac: list[list[float]] = []
    read: list[np.ndarray] = []
    for level in cal.levels_mv:
        dac.append(write_mv(level))
        if settle:
            time.sleep(cal.settle_s)
        read.append(np.median([scan() for _ in range(cal.scans_per_level)], axis=0))
    d, r = np.array(dac), np.array(read)
    return [fit_channel(ch, d[:, k].tolist(), r[:, k].tolist(), cal, rail_mv)
            for k, ch in enumerate(channels)]


def calibrate_emulated(vehicle: VehicleConfig, params: StimulusParams, file: str,
                       faults: dict[str, PinFault] | None = None) -> list[ChannelFit]:
    """:func:`measure` through the emulated chain (module docstring); ``faults``: pin faults
    to set first (channel -> fault), to see the refusals.

    Raises:
        ConfigError: the vehicle has no ADS1256 section, or a channel no DAC output.
        AdcError: the driver's set-up failed.
    """
    chain = DacChain(vehicle, params.model_copy(update={"correction": {}}), file)
    try:
        for ch, f in (faults or {}).items():
            chain.pin_fault(ch, f)
        ads = chain.ads
        dev = PinsDevice(ShimConfig.model_validate_json(chain.config_path.read_text(
            encoding="utf-8")))
        lines = LineRequest(dev, {ads.drdy_line}, {ads.cs_line} | (
            set() if ads.reset_line is None else {ads.reset_line}))
        adc = Ads1256Adc(ads, vehicle.channels, SpiDev.on(dev), lines, Value.INACTIVE,
                         Value.ACTIVE, time.monotonic_ns, _spin_ns)
        adc.setup()

        def write_mv(level: float) -> list[float]:
            chain.send(np.full(len(chain.channels), level), time.monotonic_ns())
            return [chain.dac.mv_of_code(c) for c in chain.sent[-1].codes]

        def scan() -> Sequence[float]:
            sample = None
            while sample is None:
                sample = adc.scan()
            return sample.values

        fits = measure(write_mv, scan, chain.channels, params.calibration,
                       params.analog.rail_mv)
        adc.close()
        return fits
    finally:
        chain.close()


def _spin_ns(ns: int) -> None:
    end = time.perf_counter_ns() + ns
    while time.perf_counter_ns() < end:
        pass


__all__ = ["GAIN_RANGE", "ChannelFit", "calibrate_emulated", "fit_channel", "measure"]
