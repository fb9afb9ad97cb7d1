"""The emulated bench's files: the shared memory between the bench's DAC and the
program's ADC (:mod:`hil.sim.pins.shared`) and the device shim's configuration
(:class:`~hil.sim.pins.device.ShimConfig`), in a fresh temporary folder, and the
environment that selects the shim for a process (:meth:`EmulatedPins.env`: the stand-in
packages first on ``PYTHONPATH``, :data:`~hil.sim.pins.device.ENV_CONFIG` naming the
configuration).

``hil run --dut process --stimulus dac`` (:class:`hil.dut.pins.chain.DacChain`) writes the
DAC model from the bench's own code and gives only the program the environment. With
``dac_on_shim`` the configuration also puts the bench's DAC behind the stand-in
``spidev`` at ``stimulus.dac``'s address, so a bench process with the same environment
(``hil bench --stimulus dac``) reaches it as it would the real chip.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from firmware_bridge.config import Ads1256Config
from firmware_bridge.errors import ConfigError
from hil.sim.pins.config import StimulusParams
from hil.sim.pins.device import ENV_CONFIG, DacShim, ShimConfig
from hil.sim.pins.shared import PinsShared

#: the stand-in spidev / gpiod packages, put first on a process's PYTHONPATH
SHIM_DIR = Path(__file__).resolve().parent / "shim"


class EmulatedPins:
    """The files of one emulated bench (module docstring); :meth:`close` removes them.

    Raises:
        ConfigError: ``dac_on_shim`` with the DAC at the ADS1256's SPI address.
    """

    def __init__(self, ads: Ads1256Config, params: StimulusParams, *,
                 dac_on_shim: bool = False) -> None:
        dac = params.dac
        if dac_on_shim and (dac.spi_bus, dac.spi_device) == (ads.spi_bus, ads.spi_device):
            raise ConfigError("bench config", "stimulus.dac.spi_device", (
                f"spidev{dac.spi_bus}.{dac.spi_device} is the ADS1256's too (adc_driver."
                "ads1256): the emulated bench needs them apart"))
        self.dir = Path(tempfile.mkdtemp(prefix="qolo-pins-"))
        self.shared = PinsShared.create(self.dir / "pins.shm")
        self.config_path = self.dir / "shim.json"
        shim_dac = None if not dac_on_shim else DacShim(
            spi_bus=dac.spi_bus, spi_device=dac.spi_device,
            external_vref_mv=None if dac.internal_reference else dac.vref_mv,
            zero_code_error_mv=dac.zero_code_error_mv, wiring=dict(dac.wiring))
        self.config_path.write_text(ShimConfig(
            shared_path=str(self.shared.path), analog=params.analog, vref_mv=ads.vref_mv,
            clkin_hz=ads.clkin_hz, sclk_hz=ads.spi_max_speed_hz, cs_line=ads.cs_line,
            reset_line=ads.reset_line, spi_bus=ads.spi_bus, spi_device=ads.spi_device,
            dac=shim_dac).model_dump_json(), encoding="utf-8")

    def env(self) -> dict[str, str]:
        """This process's environment with the shim selected (module docstring)."""
        path = os.environ.get("PYTHONPATH", "")
        return {**os.environ, ENV_CONFIG: str(self.config_path),
                "PYTHONPATH": os.pathsep.join(p for p in (str(SHIM_DIR), path) if p)}

    def close(self) -> None:
        """Remove the shared file and the configuration (safe to call twice)."""
        if self.dir.exists():
            self.shared.close(remove=True)
            self.config_path.unlink(missing_ok=True)
            self.dir.rmdir()


__all__ = ["SHIM_DIR", "EmulatedPins"]
