"""``hil calibrate-stimulus --read-back program``: the stimulus calibration with the readings
taken from the program itself, as a real bench must: the vehicle's ``qolo-controller
--adc ads1256`` sends what its driver read in its ADC debug frames
(``status.adc_debug_period_ns``, :mod:`firmware_bridge.can.adc_debug`) and the bench
decodes them off the bus (:class:`hil.dut.adc_readback.AdcReadback`).

The same steps and fit as the in-process calibration (:func:`hil.dut.pins.calibrate.measure`):
every channel stepped through ``stimulus.calibration.levels_mv``; after each step
``settle_s``, then the first :data:`DISCARD_AFTER_STEP` debug samples received are
dropped (one may have been converted before the step: a debug frame carries the newest
sample at its motion tick), and the median of the next ``scans_per_level`` samples is
the channel's reading.

Two ways to run it:

* :func:`calibrate_program_emulated`: the bench starts the program on a fresh
  ``udp_multicast`` group with the device shim (the emulated chain of ``hil run --dut
  process --stimulus dac``) and simulates the drives on that bus;
* :func:`calibrate_program_external`: a real bench: the program runs on the vehicle
  computer (started by the user, its vehicle file with the debug frame on), the drives
  are real, the bench writes the DAC through ``spidev`` and listens on its bus.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import can
import numpy as np

from firmware_bridge.can.bus import open_bus
from firmware_bridge.config import CanConfig, VehicleConfig, nominal_profile_path
from firmware_bridge.errors import ConfigError, QoloError
from hil.dut.adc_readback import AdcReadback
from hil.dut.pins.calibrate import ChannelFit, measure
from hil.dut.pins.chain import DacChain
from hil.dut.pins.sink import DacSink
from hil.dut.process.setup import STOP_WITHIN_S, UDP_PORTS, fresh_group
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import CalibrationParams, StimulusParams
from hil.sim.registry import make_sim_pair

#: debug samples dropped after each step (module docstring)
DISCARD_AFTER_STEP = 1
NS_PER_S = 1_000_000_000


class ReadbackError(QoloError):
    """The program's debug frames did not come (it did not start, or stopped sending)."""


def require_debug_frames(vehicle: VehicleConfig, file: str) -> None:
    """Refuse a vehicle whose program sends no ADC debug frames.

    Raises:
        ConfigError: ``status.adc_debug_period_ns`` is not set.
    """
    if vehicle.status.adc_debug_period_ns is None:
        raise ConfigError(file, "status.adc_debug_period_ns", "not set: the program sends no "
                          "ADC debug frames to read back (--read-back program)")


def measure_through_program(readback: AdcReadback, write_mv: Callable[[float], list[float]],
                            channels: Sequence[str], cal: CalibrationParams, rail_mv: float,
                            *, alive: Callable[[], str | None]) -> list[ChannelFit]:
    """:func:`~hil.dut.pins.calibrate.measure` with each reading one decoded debug sample
    (module docstring); ``alive()``: why the program cannot answer any more, or None.

    Raises:
        ReadbackError: no debug sample within ``readback_timeout_s`` (first, or next).
    """
    seen = [0]

    def next_sample() -> Sequence[float]:
        end = time.monotonic() + cal.readback_timeout_s
        while True:
            samples = readback.samples
            if len(samples) > seen[0]:
                seen[0] += 1
                return samples[seen[0] - 1].values_mv
            why = alive()
            if why is not None:
                raise ReadbackError(f"calibrate-stimulus: {why}")
            if time.monotonic() > end:
                raise ReadbackError(
                    f"calibrate-stimulus: no ADC debug frame (0x7E2) within "
                    f"{cal.readback_timeout_s:g} s (stimulus.calibration.readback_timeout_s;"
                    f" {readback.frames} debug frames so far)")
            time.sleep(cal.readback_poll_s)

    next_sample()   # the program is up and sending

    def step(level: float) -> list[float]:
        out = write_mv(level)
        time.sleep(cal.settle_s)
        seen[0] = len(readback.samples)
        for _ in range(DISCARD_AFTER_STEP):
            next_sample()
        return out

    return measure(step, next_sample, channels, cal, rail_mv, settle=False)


class _Drives(threading.Thread):
    """The vehicle's two simulated drives on ``bus``, ticked at the motion rate until stopped."""

    def __init__(self, bus: can.BusABC, vehicle: VehicleConfig) -> None:
        super().__init__(name="calibrate-drives", daemon=True)
        self.rate_hz = vehicle.motion.rate_hz
        self.sims = make_sim_pair(bus, vehicle, rng=np.random.default_rng(0),
                                  tick_rate_hz=self.rate_hz)
        self.stop_event = threading.Event()

    def run(self) -> None:
        period_ns = NS_PER_S // self.rate_hz
        t0 = due = time.monotonic_ns()
        while not self.stop_event.is_set():
            self.sims.tick(time.monotonic_ns() - t0)
            due += period_ns
            delay = due - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / NS_PER_S)
            else:
                due = time.monotonic_ns()


def calibrate_program_emulated(vehicle: VehicleConfig, params: StimulusParams, file: str,
                               faults: dict[str, PinFault] | None = None,
                               log_path: Path | None = None) -> list[ChannelFit]:
    """Start ``qolo-controller --adc ads1256 --vehicle file`` (``vehicle``: that file,
    loaded; its nominal profile) on the emulated chain with simulated drives, fit every
    channel from its debug frames (module docstring); ``faults``: pin faults set first;
    ``log_path``: the program's log (default: discarded).

    Raises:
        ConfigError: the vehicle sends no debug frames, has no ADS1256 section, or a
            channel no DAC output.
        ReadbackError: the program did not start or stopped sending.
    """
    require_debug_frames(vehicle, file)
    chain = DacChain(vehicle, params.model_copy(update={"correction": {}}), file)
    cfg = CanConfig(interface="udp_multicast", channel=fresh_group(), bitrate=vehicle.can.bitrate,
                    options={"port": int(np.random.default_rng().integers(*UDP_PORTS))})
    listen = open_bus(cfg)
    readback = AdcReadback(len(vehicle.channels))
    notifier = can.Notifier(listen, [readback])
    sim_bus = open_bus(cfg)
    drives = _Drives(sim_bus, vehicle)
    proc: subprocess.Popen[bytes] | None = None
    try:
        for ch, f in (faults or {}).items():
            chain.pin_fault(ch, f)
        cmd = [sys.executable, "-m", "firmware_bridge", "--vehicle", file, "--profile",
               str(nominal_profile_path(file)), "--adc", "ads1256", "--interface", cfg.interface,
               "--channel", str(cfg.channel), "--bitrate", str(cfg.bitrate),
               *[a for k, x in cfg.options.items() for a in ("--can-option", f"{k}={x}")],
               "--log-format", "json", "--no-record"]
        drives.start()
        with (log_path.open("wb") if log_path is not None else contextlib.nullcontext()) as log:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                    stderr=log if log is not None else subprocess.DEVNULL,
                                    env=chain.program_env())

            def alive() -> str | None:
                assert proc is not None
                code = proc.poll()
                return None if code is None else f"the program exited with code {code}"

            def write_mv(level: float) -> list[float]:
                chain.send(np.full(len(chain.channels), level), time.monotonic_ns())
                return [chain.dac.mv_of_code(c) for c in chain.sent[-1].codes]

            return measure_through_program(readback, write_mv, chain.channels,
                                           params.calibration, params.analog.rail_mv,
                                           alive=alive)
    finally:
        if proc is not None:
            _stop(proc)
        drives.stop_event.set()
        drives.join(1.0)
        notifier.stop()
        for bus in (listen, sim_bus):
            with contextlib.suppress(Exception):
                bus.shutdown()
        chain.close()


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM (the program's controlled stop), SIGKILL after :data:`STOP_WITHIN_S`."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(STOP_WITHIN_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def calibrate_program_external(vehicle: VehicleConfig, params: StimulusParams, file: str,
                               cfg: CanConfig) -> list[ChannelFit]:
    """A real bench (module docstring): the DAC through ``spidev``
    (:meth:`hil.dut.pins.sink.DacSink.open`), the program's debug frames read on ``cfg``'s bus.

    Raises:
        ConfigError: the vehicle sends no debug frames, or a channel has no DAC output.
        DacError: the DAC cannot be opened.
        CanLinkError: the bus cannot be opened.
        ReadbackError: no debug frame came.
    """
    require_debug_frames(vehicle, file)
    sink = DacSink.open(vehicle, params.model_copy(update={"correction": {}}), file)
    try:
        listen = open_bus(cfg)
        readback = AdcReadback(len(vehicle.channels))
        notifier = can.Notifier(listen, [readback])
        try:
            def write_mv(level: float) -> list[float]:
                codes = sink.send([level] * len(vehicle.channels))
                return [sink.driver.mv_of_code(c) for c in codes]

            return measure_through_program(readback, write_mv, tuple(vehicle.channels),
                                           params.calibration, params.analog.rail_mv,
                                           alive=lambda: None)
        finally:
            notifier.stop()
            with contextlib.suppress(Exception):
                listen.shutdown()
    finally:
        sink.close()


__all__ = ["DISCARD_AFTER_STEP", "ReadbackError", "calibrate_program_emulated",
           "calibrate_program_external", "measure_through_program", "require_debug_frames"]
