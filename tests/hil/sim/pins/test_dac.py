"""The bench's DAC driver against the DAC8568 model (hil/sim/pins/dac8568.py), and the
DAC configurations the hardware cannot do. The datasheet's numbers are restated here."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from hil.dut.pins.dac import DacDriver, frame, setup_frames, update_frames
from hil.sim.pins.config import DacConfig
from hil.sim.pins.dac8568 import Dac8568Model

#: DAC8568 datasheet: VOUT = 2 · 2.5 V · D / 65536 on the internal reference
FULL_SCALE_MV = 5000.0
CODES = 65536


def make(cfg: DacConfig | None = None) -> tuple[DacDriver, Dac8568Model, list]:
    seen: list = []
    chip = Dac8568Model(zero_code_error_mv=1.0, on_output=lambda t, v: seen.append(v))
    drv = DacDriver(cfg or DacConfig(), chip)
    drv.setup()
    return drv, chip, seen


def test_frames_byte_exact() -> None:
    assert frame(3, 2, 0xABCD) == [0x03, 0x2A, 0xBC, 0xD0]
    assert setup_frames(DacConfig()) == [
        [0x07, 0, 0, 0], [0x08, 0, 0, 0x01], [0x06, 0, 0, 0], [0x04, 0, 0, 0xFF], [0x05, 0, 0, 0]]
    assert update_frames([1, 2, 3]) == [[0, 0x00, 0x00, 0x10], [0, 0x10, 0x00, 0x20],
                                        [0x02, 0x20, 0x00, 0x30]]


def test_setup_and_update_all_at_once() -> None:
    drv, chip, seen = make()
    assert chip.internal_ref and chip.violations == [] and chip.mode == 1
    codes = [0, 1000, 16384, 32768, 49152, 60000, 65535, 7]
    n_before = len(seen)
    drv.write_codes(codes)
    # the 8 outputs change together: one output event for the whole update
    assert len(seen) == n_before + 1
    for ch, c in enumerate(codes):
        assert chip.output_mv(ch) == pytest.approx(max(FULL_SCALE_MV * c / CODES, 1.0))


def test_input_register_waits_for_ldac() -> None:
    _, chip, _ = make()
    chip.command(int.from_bytes(bytes(frame(0, 4, 30000)), "big"))     # write input 4 only
    assert chip.output_mv(4) == pytest.approx(1.0)                       # zero code error
    chip.command(int.from_bytes(bytes(frame(1, 4)), "big"))              # software LDAC
    assert chip.output_mv(4) == pytest.approx(FULL_SCALE_MV * 30000 / CODES)
    chip.command(int.from_bytes(bytes([0x06, 0, 0, 0x01]), "big"))      # channel 0 transparent
    chip.command(int.from_bytes(bytes(frame(0, 0, 100)), "big"))
    assert chip.dac[0] == 100


def test_power_down_reference_and_incomplete_frame() -> None:
    drv, chip, _ = make()
    drv.write_codes([40000] * 8)
    chip.command(int.from_bytes(bytes([0x04, 0, 0x03, 0x04]), "big"))   # ch 2 Hi-Z
    assert chip.output_mv(2) == 0.0 and chip.output_mv(1) > 0
    chip.writebytes([0x03, 0x10, 0x00])                                  # SYNC high too soon
    assert chip.dac[1] == 40000 and "3 bytes" in chip.violations[-1]
    chip.command(int.from_bytes(bytes([0x08, 0, 0, 0]), "big"))         # reference off
    assert chip.outputs_mv() == [0.0] * 8


def test_frozen_chip_stops_updating() -> None:
    drv, chip, _ = make()
    drv.write_codes([10000] * 8)
    chip.frozen = True
    drv.write_codes([50000] * 8)
    assert chip.dac == [10000] * 8


def test_code_of_mv_within_range() -> None:
    drv = DacDriver(DacConfig(code_min=100, code_max=60000), None)
    assert drv.code_of_mv(2500.0) == 32768
    assert drv.code_of_mv(-5.0) == 100 and drv.code_of_mv(6000.0) == 60000


@pytest.mark.parametrize("bad,key", [
    ({"spi_max_speed_hz": 50_000_001}, "spi_max_speed_hz"),
    ({"code_min": 500, "code_max": 400}, "code_min"),
    ({"code_max": 65536}, "code_max"),
    ({"vref_mv": 2000.0}, "vref_mv"),
    ({"internal_reference": False, "vref_mv": 3000.0}, "vref_mv"),
    ({"wiring": {0: 1, 1: 1}}, "wiring"),
    ({"chip": "dac7568"}, "chip"),
])
def test_impossible_configuration_refused(bad: dict, key: str) -> None:
    with pytest.raises(ValidationError, match=key):
        DacConfig(**bad)


def test_speed_limit_is_checked_by_the_model_too() -> None:
    chip = Dac8568Model()
    chip.max_speed_hz, chip.mode = 60_000_000, 1
    chip.writebytes(frame(3, 0, 1))
    assert any("SCLK" in v for v in chip.violations)
