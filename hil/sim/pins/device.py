"""The ADS1256 the program's process talks to under ``--stimulus dac``: the chip model
(:mod:`hil.sim.pins.ads1256`) on the wall clock, its inputs the analog path
(:mod:`hil.sim.pins.analog`) fed from the bench's shared memory
(:mod:`hil.sim.pins.shared`), every conversion read out logged back there.

The stand-in ``spidev`` and ``gpiod`` packages (``hil/sim/pins/shim``, put first on the
program's ``PYTHONPATH`` by the bench) reach it through :func:`device`; which file
to attach is in the environment (:data:`ENV_CONFIG`: a JSON :class:`ShimConfig` the
bench wrote). Nothing in ``firmware_bridge`` knows of it.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import Field

from firmware_bridge.config.strict import PosFloat, PosInt, Strict
from hil.sim.pins.ads1256 import AINCOM, Ads1256Model, Value
from hil.sim.pins.analog import AnalogPath, PinFault
from hil.sim.pins.config import ADC_INPUTS, AdcInput, AnalogPathConfig, DacChannel
from hil.sim.pins.dac8568 import Dac8568Model
from hil.sim.pins.shared import PinsShared

#: the environment variable naming the bench's :class:`ShimConfig` file
ENV_CONFIG = "QOLO_HIL_PINS"


class DacShim(Strict):
    """The bench's DAC behind the stand-in ``spidev`` (``hil bench --stimulus dac`` on the
    emulated bench): where it answers, its reference and wiring (``stimulus.dac``)."""

    spi_bus: Annotated[int, Field(ge=0, le=255)]
    spi_device: Annotated[int, Field(ge=0, le=255)]
    external_vref_mv: PosFloat | None = None
    zero_code_error_mv: Annotated[float, Field(ge=0, le=10.0, allow_inf_nan=False)]
    wiring: dict[DacChannel, AdcInput]


class ShimConfig(Strict):
    """What the shim needs: the shared file, the analog path, the chip's clocks; ``dac``:
    the bench's DAC too, where the bench process opens it through the shim (None: the
    bench writes the DAC model directly)."""

    shared_path: str = Field(min_length=1)
    analog: AnalogPathConfig
    vref_mv: PosFloat
    clkin_hz: PosInt
    sclk_hz: PosInt
    cs_line: Annotated[int, Field(ge=0)]
    reset_line: Annotated[int, Field(ge=0)] | None = None
    #: the ADS1256's SPI address (``adc_driver.ads1256``): spidev answers there
    spi_bus: Annotated[int, Field(ge=0, le=255)] = 0
    spi_device: Annotated[int, Field(ge=0, le=255)] = 0
    dac: DacShim | None = None


class PinsDevice:
    """The chip with its inputs wired to the shared memory (module docstring)."""

    def __init__(self, cfg: ShimConfig) -> None:
        self.cfg = cfg
        self.shared = PinsShared.attach(Path(cfg.shared_path))
        self.analog = AnalogPath(cfg.analog)
        self._origin_ns = time.monotonic_ns()
        self._seen_update_ns: int | None = None
        self._seen_faults = [0] * ADC_INPUTS
        self.lock = threading.Lock()
        #: DRDY polls since the last SPI transfer or output change (the driver waiting)
        self.polls_in_a_row = 0
        self.chip = Ads1256Model(cfg.vref_mv, cfg.sclk_hz, cfg.clkin_hz,
                                 clock_ns=time.monotonic_ns, pin_mv=self._pin_mv,
                                 on_data=self._on_data)

    def _pin_mv(self, ain: int, t_ns: int) -> float:
        if ain >= ADC_INPUTS or ain == AINCOM:
            return 0.0
        mono = self._origin_ns + t_ns
        seen = self.shared.read_inputs()
        if seen is None:   # the bench is mid-write: its update is not there yet
            return self.analog.pin_mv(ain, mono)
        t_upd, dac_mv, faults = seen
        if t_upd != self._seen_update_ns:
            self._seen_update_ns = t_upd
            self.analog.set_dac(min(t_upd, mono), dac_mv)
        for i, f in enumerate(faults):
            if f != self._seen_faults[i]:
                self._seen_faults[i] = f
                self.analog.set_fault(mono, i, PinFault(f))
        return self.analog.pin_mv(ain, mono)

    def _on_data(self, t_ns: int, ain: int, code: int, mv: float) -> None:
        self.shared.log_read(self._origin_ns + t_ns, ain, code, mv)

    def set_output(self, line: int, value: Value) -> None:
        """The driver drove an output line: CS (low: a transaction) or RESET (released:
        the chip resets); another line is not wired to the chip."""
        self.polls_in_a_row = 0
        if line == self.cfg.cs_line:
            self.chip.cs(value == Value.INACTIVE)
        elif line == self.cfg.reset_line and value == Value.ACTIVE:
            self.chip.hardware_reset()

    def drdy_low(self) -> bool:
        """DRDY as the pin shows it (the bench may hold it stuck high)."""
        self.chip.drdy_stuck_high = self.shared.drdy_stuck()
        return self.chip.drdy_low()


def pins_of_outputs(wiring: dict[int, int], volts_mv: list[float]) -> list[float]:
    """The ADC inputs' DAC voltages (mV, AIN0..7) from the DAC's outputs through ``wiring``
    (output -> input); an input no output drives sits at ground."""
    pins = [0.0] * ADC_INPUTS
    for ch, ain in wiring.items():
        pins[ain] = volts_mv[ch]
    return pins


class DacDevice:
    """The bench's DAC (:class:`~hil.sim.pins.dac8568.Dac8568Model`) whose outputs, through
    the wiring, are the ADC inputs' DAC voltages in the shared file."""

    def __init__(self, cfg: ShimConfig) -> None:
        assert cfg.dac is not None
        self.wiring = cfg.dac.wiring
        self.shared = PinsShared.attach(Path(cfg.shared_path))
        self.chip = Dac8568Model(external_vref_mv=cfg.dac.external_vref_mv,
                                 zero_code_error_mv=cfg.dac.zero_code_error_mv,
                                 clock_ns=time.monotonic_ns, on_output=self._on_output)

    def _on_output(self, t_ns: int, volts_mv: list[float]) -> None:
        self.shared.write_dac(t_ns, pins_of_outputs(self.wiring, volts_mv))


@dataclass
class _Holder:
    device: PinsDevice | None = None
    dac: DacDevice | None = None


_HOLDER = _Holder()
_OPEN_LOCK = threading.Lock()


def shim_config() -> ShimConfig:
    """The configuration :data:`ENV_CONFIG` names.

    Raises:
        OSError: :data:`ENV_CONFIG` is not set, or its file cannot be read or is not valid.
    """
    path = os.environ.get(ENV_CONFIG)
    if not path:
        raise OSError(f"the --stimulus dac device shim needs {ENV_CONFIG} (set by the bench)")
    try:
        return ShimConfig.model_validate_json(Path(path).read_text(encoding="utf-8"))
    except ValueError as err:
        raise OSError(f"{path}: {err}") from None


def device() -> PinsDevice:
    """The process's one ADC chip (spidev and gpiod share it), made at the first call.

    Raises:
        OSError: as :func:`shim_config`, or the shared file cannot be read.
    """
    with _OPEN_LOCK:
        if _HOLDER.device is None:
            _HOLDER.device = PinsDevice(shim_config())
        return _HOLDER.device


def dac_device(bus: int, dev: int) -> DacDevice | None:
    """The bench's DAC when the configuration puts one at ``spidev<bus>.<dev>``, else None
    (the ADC is there). Made at the first call.

    Raises:
        OSError: as :func:`shim_config`, or the shared file cannot be read, or neither
            chip is at that address.
    """
    with _OPEN_LOCK:
        cfg = shim_config()
        if cfg.dac is None or (cfg.dac.spi_bus, cfg.dac.spi_device) != (bus, dev):
            if (cfg.spi_bus, cfg.spi_device) != (bus, dev):
                raise OSError(f"no emulated chip at spidev{bus}.{dev} (the ADS1256 is at "
                              f"spidev{cfg.spi_bus}.{cfg.spi_device}" + (
                                  "" if cfg.dac is None else f", the DAC at spidev"
                                  f"{cfg.dac.spi_bus}.{cfg.dac.spi_device}") + ")")
            return None
        if _HOLDER.dac is None:
            _HOLDER.dac = DacDevice(cfg)
        return _HOLDER.dac


__all__ = ["ENV_CONFIG", "DacDevice", "DacShim", "PinsDevice", "ShimConfig", "dac_device", "device",
           "pins_of_outputs", "shim_config"]
