"""The DAC as the bench's stimulus sink: scripted millivolts of the vehicle's channels →
DAC codes (the bench config's ``stimulus.correction`` undone, the code range clipped) →
the DAC driver (:class:`hil.dut.pins.dac.DacDriver`).

The emulated chain (:class:`hil.dut.pins.chain.DacChain`) builds one on the chip model;
``hil bench --stimulus dac`` and ``hil calibrate-stimulus --read-back program
--interface …`` open one on ``spidev`` (:meth:`DacSink.open`): the real
``/dev/spidev<bus>.<device>``, or the device shim when the bench's environment selects it
(``hil/sim/pins/shim`` first on ``PYTHONPATH`` and ``QOLO_HIL_PINS`` naming its config,
as the program's; docs/hil-wiring.md).
"""

from __future__ import annotations

from collections.abc import Sequence

from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.dut.pins.dac import DacDriver
from hil.sim.pins.config import DAC_CHANNELS, StimulusParams


def dac_outputs(vehicle: VehicleConfig, params: StimulusParams, file: str) -> list[int]:
    """The DAC output driving each vehicle channel's ADC input (vehicle channel order).

    Raises:
        ConfigError: the vehicle has no ``adc_driver.ads1256`` section, or a channel's
            input is driven by no DAC output of ``stimulus.dac.wiring``.
    """
    ads = vehicle.adc_driver.ads1256
    if ads is None:
        raise ConfigError(file, "adc_driver.ads1256",
                          "missing: --stimulus dac runs the program with --adc ads1256")
    dac_of_ain = {ain: ch for ch, ain in params.dac.wiring.items()}
    ains = [ads.channels[c] for c in vehicle.channels]
    missing = [c for c, a in zip(vehicle.channels, ains, strict=True) if a not in dac_of_ain]
    if missing:
        raise ConfigError(file, "stimulus.dac.wiring",
                          f"no DAC output drives the input of {', '.join(missing)}")
    return [dac_of_ain[a] for a in ains]


class DacSink:
    """Scripted samples to DAC codes to the driver (module docstring).

    Args:
        vehicle: the program's vehicle (channels, ADS1256 inputs).
        params: the bench config's ``stimulus:``.
        file: the vehicle file, for error messages.
        driver: the DAC driver, set up.
    """

    def __init__(self, vehicle: VehicleConfig, params: StimulusParams, file: str,
                 driver: DacDriver) -> None:
        self.outputs = dac_outputs(vehicle, params, file)
        self.driver = driver
        self._corr = [params.correction.get(c) for c in vehicle.channels]

    @classmethod
    def open(cls, vehicle: VehicleConfig, params: StimulusParams, file: str) -> DacSink:
        """The DAC on ``spidev`` (real or shim: module docstring), set up.

        Raises:
            ConfigError: as :func:`dac_outputs`.
            DacError: spidev is missing or the device cannot be opened (one line).
        """
        dac_outputs(vehicle, params, file)   # refused before the device is touched
        return cls(vehicle, params, file, DacDriver.open_spidev(params.dac))

    def codes_of(self, scripted_mv: Sequence[float]) -> list[int]:
        """The 8 DAC codes for one sample (channels in vehicle order, mV): each channel's
        correction undone first; outputs no channel uses keep their code."""
        codes = list(self.driver.codes)
        for k, mv in enumerate(scripted_mv):
            c = self._corr[k]
            want = float(mv) if c is None else (float(mv) - c.offset_mv) / c.gain
            codes[self.outputs[k]] = self.driver.code_of_mv(want)
        return codes[:DAC_CHANNELS]

    def send(self, scripted_mv: Sequence[float]) -> tuple[int, ...]:
        """Write one sample now; the code of each channel (vehicle order)."""
        codes = self.codes_of(scripted_mv)
        self.driver.write_codes(codes)
        return tuple(codes[d] for d in self.outputs)

    def close(self) -> None:
        """Close the DAC's device."""
        self.driver.close()


__all__ = ["DacSink", "dac_outputs"]
