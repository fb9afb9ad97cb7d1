"""The emulated bench's DAC behind the stand-in ``spidev``: opened at ``stimulus.dac``'s
address, the bench's own DAC driver sets the ADC inputs' voltages in the shared file;
an address where no chip is, or a DAC at the ADC's address, is refused."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from hil.dut.pins.dac import DacDriver
from hil.dut.pins.sink import DacSink
from hil.sim.pins import device as dev
from hil.sim.pins.config import DacConfig, StimulusParams
from hil.sim.pins.emulated import EmulatedPins
from hil.sim.pins.shim.spidev import SpiDev

ROOT = Path(__file__).resolve().parents[4]
VEHICLE = load_vehicle(ROOT / "scenarios/process/vehicles/qolo_process.yaml")
ADS = VEHICLE.adc_driver.ads1256
#: the DAC8568's ideal output at mid-scale on its internal 2.5 V reference, mV
MID_CODE, MID_MV = 32768, 2500.0


@pytest.fixture
def pins(monkeypatch: pytest.MonkeyPatch) -> Iterator[EmulatedPins]:
    assert ADS is not None
    p = EmulatedPins(ADS, StimulusParams(dac=DacConfig(wiring={0: 2, 1: 0})), dac_on_shim=True)
    monkeypatch.setenv(dev.ENV_CONFIG, str(p.config_path))
    monkeypatch.setattr(dev, "_HOLDER", dev._Holder())   # this test's devices only
    yield p
    p.close()


def test_the_bench_driver_reaches_the_dac_model_through_the_stand_in(pins: EmulatedPins) -> None:
    spi = SpiDev()
    spi.open(0, 1)     # stimulus.dac's default address (the ADS1256 is at 0.0)
    drv = DacDriver(DacConfig(), spi)
    drv.setup()
    drv.write_codes([MID_CODE, MID_CODE // 2, *[0] * 6])
    seen = pins.shared.read_inputs()
    assert seen is not None
    _, mv, _ = seen
    # wiring: output 0 -> AIN2, output 1 -> AIN0; an input no output drives sits at 0 V
    assert mv[2] == pytest.approx(MID_MV) and mv[0] == pytest.approx(MID_MV / 2)
    assert mv[1] == 0.0


def test_no_chip_at_the_address_is_one_line(pins: EmulatedPins) -> None:
    with pytest.raises(OSError, match=r"no emulated chip at spidev0\.2 \(the ADS1256 is at "
                       r"spidev0\.0, the DAC at spidev0\.1\)"):
        SpiDev().open(0, 2)


def test_a_dac_at_the_adcs_address_is_refused() -> None:
    assert ADS is not None
    with pytest.raises(ConfigError, match="stimulus.dac.spi_device: spidev0.0 is the ADS1256"):
        EmulatedPins(ADS, StimulusParams(dac=DacConfig(spi_device=0)), dac_on_shim=True)


def test_a_channel_no_dac_output_drives_is_refused_before_the_device() -> None:
    with pytest.raises(ConfigError, match="no DAC output drives the input of fsr1"):
        DacSink.open(VEHICLE, StimulusParams(dac=DacConfig(wiring={1: 1})), "v.yaml")
