"""The ADS1256 driver against the register-level chip model (tests/support/ads1256_model.py):
set-up byte-exact, exact mV for known codes, and a DRDY that never falls, a missing
SYNC and full-scale codes giving what the datasheet implies and a sensor-health fault;
the seam's contract (tests/support/adc_contract.py), its figures and its close."""

from __future__ import annotations

import select
from collections.abc import Mapping
from typing import ClassVar

import pytest

from firmware_bridge.adc import AdcSource
from firmware_bridge.adc.ads1256 import Ads1256Adc, code_to_mv, decode_code, setup_transactions
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import AdcError
from firmware_bridge.faults import FaultKind
from firmware_bridge.safety.health import SensorHealth
from tests.support.adc_contract import AdcSourceContract
from tests.support.ads1256_model import Ads1256Model, FakeLineRequest, FakeSpiDev, Value

VEHICLE = load_vehicle("qolo")
CFG = VEHICLE.adc_driver.ads1256
assert CFG is not None


def make(chip: Ads1256Model | None = None, cfg=CFG) -> tuple[Ads1256Adc, Ads1256Model]:
    chip = chip or Ads1256Model(vref_mv=cfg.vref_mv, sclk_hz=cfg.spi_max_speed_hz)
    adc = Ads1256Adc(cfg, VEHICLE.channels, FakeSpiDev(chip),
                     FakeLineRequest(chip, cfg.drdy_line, cfg.cs_line, cfg.reset_line),
                     Value.INACTIVE, Value.ACTIVE, lambda: chip.t_ns, chip.advance)
    return adc, chip


def test_setup_sequence_is_byte_exact() -> None:
    adc, chip = make()
    adc.setup()
    # RESET, SDATAC, WREG STATUS..DRATE (ACAL on, buffer off; MUX AIN0/AINCOM;
    # ADCON PGA 1; DRATE 30 kSPS), RREG of the same four, SELFCAL
    assert chip.log == [[0xFE], [0x0F], [0x50, 0x03, 0x04, 0x08, 0x00, 0xF0],
                        [0x10, 0x03], [0xF0]]
    assert chip.log == setup_transactions(CFG, 0)
    assert chip.regs[:4] == [0x34, 0x08, 0x00, 0xF0] and not chip.rdatac
    assert chip.violations == []


def test_setup_with_buffer_and_gain() -> None:
    cfg = CFG.model_copy(update={"input_buffer": True, "pga_gain": 8, "data_rate_sps": 1000})
    assert setup_transactions(cfg, 3)[2] == [0x50, 0x03, 0x06, 0x38, 0x03, 0xA1]


@pytest.mark.parametrize(("code", "mv"), [
    (0x000000, 0.0), (0x7FFFFF, 5000.0), (0x000001, 5000.0 / 0x7FFFFF),
    (0xFFFFFF, -5000.0 / 0x7FFFFF), (0x400000, 5000.0 * 0x400000 / 0x7FFFFF),
    (0x800000, -5000.0 * 0x800000 / 0x7FFFFF),
])
def test_codes_to_mv_exactly(code: int, mv: float) -> None:
    signed = decode_code(code >> 16, (code >> 8) & 0xFF, code & 0xFF)
    assert code_to_mv(signed, 2500.0, 1) == mv


def test_pga_divides_the_full_scale() -> None:
    assert code_to_mv(0x7FFFFF, 2500.0, 64) == 5000.0 / 64


def test_a_scan_reads_every_channel_settled_and_in_order() -> None:
    adc, chip = make()
    chip.inputs_mv[:7] = [100.0, 700.0, 1500.0, 2500.0, 3333.0, 20.0, 4000.0]
    adc.setup()
    for _ in range(3):
        s = adc.scan()
        assert s is not None
        lsb = 5000.0 / 0x7FFFFF
        for got, want in zip(s.values, chip.inputs_mv[:7], strict=True):
            assert abs(got - want) <= lsb / 2 + 1e-12
    assert chip.violations == [] and adc.counters.samples == 3
    # MUX cycling: SYNC, WREG MUX (next channel), WAKEUP, RDATA per channel
    cyc = chip.log[5:9]
    assert cyc == [[0xFC], [0x51, 0x00, 0x18], [0x00], [0x01]]
    # fast enough for the intent loop: 7 channels well inside one 150 Hz tick
    t0 = chip.t_ns
    adc.scan()
    assert chip.t_ns - t0 < 1e9 / VEHICLE.intent.rate_hz


def _health_after(adc: Ads1256Adc, chip: Ads1256Model, scans: int) -> str | None:
    health = SensorHealth.from_config(VEHICLE)
    cause = None
    for _ in range(scans):  # one scan per intent tick, as the controller reads them
        chip.advance(round(1e9 / VEHICLE.intent.rate_hz))
        adc.scan()
        cause = health.check_sample(adc.read(chip.t_ns), chip.t_ns)
        if cause is not None:
            return cause
    return cause


def test_a_drdy_that_never_falls_is_a_stale_sample_fault() -> None:
    adc, chip = make()
    adc.setup()
    chip.inputs_mv[:7] = [500.0 + 10 * i for i in range(7)]
    assert adc.scan() is not None
    chip.drdy_stuck_high = True
    cause = _health_after(adc, chip, 10)
    assert adc.counters.drdy_timeouts >= 1
    assert cause is not None and cause.kind is FaultKind.SENSOR_STALE


def test_drdy_never_falling_at_start_fails_with_one_line() -> None:
    chip = Ads1256Model()
    chip.drdy_stuck_high = True
    adc, _ = make(chip)
    with pytest.raises(AdcError, match="no DRDY within"):
        adc.setup()


def test_a_missing_sync_gives_discarded_data_and_a_stale_fault() -> None:
    adc, chip = make()
    adc.setup()
    chip.inputs_mv[:7] = [500.0, 3000.0, 500.0, 3000.0, 500.0, 3000.0, 500.0]
    assert adc.scan() is not None
    chip.drop_sync = True
    assert adc.scan() is None and adc.counters.unsettled == 1
    cause = _health_after(adc, chip, 10)
    assert cause is not None and cause.kind is FaultKind.SENSOR_STALE
    chip.drop_sync = False
    assert adc.scan() is not None  # recovers once SYNC works again


def test_without_sync_the_model_mixes_the_channels() -> None:
    """The model itself, per datasheet: a MUX change without SYNC gives a blend."""
    chip = Ads1256Model()
    chip.inputs_mv[0], chip.inputs_mv[1] = 1000.0, 3000.0
    chip.cs(True)
    chip.write([0x0F, 0x51, 0x00, 0x08])  # SDATAC, MUX = AIN0/AINCOM
    chip.write([0xFC, 0x00])
    chip.cs(False)
    chip.advance(1_000_000)
    assert chip._data == chip.code_of(1000.0)
    chip.cs(True)
    chip.write([0x51, 0x00, 0x18])        # MUX = AIN1, no SYNC
    chip.cs(False)
    chip.advance(34_000)                  # one 30 kSPS conversion
    assert chip._data == chip.code_of(2000.0)


@pytest.mark.parametrize(("mv", "kind"), [(6000.0, FaultKind.SENSOR_SATURATED),
                                          (-6000.0, FaultKind.SENSOR_OUT_OF_RANGE)])
def test_full_scale_codes_are_a_saturation_or_range_fault(mv: float, kind: FaultKind) -> None:
    adc, chip = make()
    chip.inputs_mv[:7] = [500.0 + i for i in range(7)]
    chip.inputs_mv[2] = mv
    adc.setup()
    s = adc.scan()
    assert s is not None and abs(s.values[2]) >= 5000.0  # clipped at full scale
    cause = SensorHealth.from_config(VEHICLE).check_sample(s, chip.t_ns)
    assert cause is not None and cause.kind is kind and cause.subject == "fsr3"


@pytest.mark.parametrize("falls", [True, False])
def test_a_wait_descheduled_past_its_deadline_looks_once_more(falls: bool) -> None:
    """The driver's thread descheduled across the DRDY deadline while DRDY fell: one last
    look finds it (a fresh-clone CI's calibration through the emulated chain failed
    "self-calibration did not end within 0.005 s" under load); a DRDY that never falls
    still times out."""
    class Lines:
        reads = 0

        def get_value(self, line: int) -> Value:
            self.reads += 1
            return Value.INACTIVE if falls and self.reads > 1 else Value.ACTIVE   # low: ready

    clock = iter([0, CFG.drdy_timeout_s * 2e9])   # the deadline, then well past it
    lines = Lines()
    adc = Ads1256Adc(CFG, VEHICLE.channels, FakeSpiDev(Ads1256Model()), lines,
                     Value.INACTIVE, Value.ACTIVE, lambda: int(next(clock)), lambda ns: None)
    assert adc.wait_drdy() is falls
    assert lines.reads == 2


def test_registers_that_do_not_read_back_fail_at_start() -> None:
    class Deaf(FakeSpiDev):
        def readbytes(self, n: int) -> list[int]:
            super().readbytes(n)
            return [0xFF] * n

    chip = Ads1256Model()
    adc = Ads1256Adc(CFG, VEHICLE.channels, Deaf(chip),
                     FakeLineRequest(chip, CFG.drdy_line, CFG.cs_line, CFG.reset_line),
                     Value.INACTIVE, Value.ACTIVE, lambda: chip.t_ns, chip.advance)
    with pytest.raises(AdcError, match="read back"):
        adc.setup()


def test_open_device_without_the_packages_or_device_is_one_line() -> None:
    from firmware_bridge.clock import SimClock

    with pytest.raises(AdcError) as err:
        Ads1256Adc.open_device(CFG, VEHICLE.channels, SimClock())
    assert "\n" not in str(err.value) and str(err.value).startswith("ads1256: ")


def test_the_channel_map_must_match_the_vehicle(tmp_path) -> None:
    from pathlib import Path

    import yaml

    from firmware_bridge.errors import ConfigError

    data = yaml.safe_load(Path("firmware_bridge/vehicles/qolo.yaml").read_text())
    del data["adc_driver"]["ads1256"]["channels"]["thumb_right"]
    data["nominal_profile"] = str(Path("firmware_bridge/vehicles/qolo_nominal.yaml").resolve())
    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"adc_driver.ads1256.channels: .*thumb_right"):
        load_vehicle(p)


def test_read_never_returns_a_sample_from_after_now() -> None:
    adc, chip = make()
    chip.inputs_mv[:7] = [500.0 + 10 * i for i in range(7)]
    adc.setup()
    first = adc.scan()
    second = adc.scan()
    assert first is not None and second is not None
    assert adc.read(second.t_ns) is second and adc.read(second.t_ns - 1) is first


def test_each_published_scan_makes_the_arrival_pipe_readable_and_a_read_consumes_it() -> None:
    """The scan thread's pipe is what the program's loop waits on (the intent step runs
    on the scan); a finished scan a read has not served says when it was taken."""
    adc, chip = make()
    adc.setup()
    fd = adc.arrival_fd
    assert select.select([fd], [], [], 0)[0] == []
    first = adc.scan()
    second = adc.scan()
    assert first is not None and second is not None
    assert select.select([fd], [], [], 0)[0] == [fd]
    assert adc.next_sample_ns(first.t_ns) == second.t_ns
    assert adc.next_sample_ns(second.t_ns) is None
    assert adc.read(second.t_ns) is second
    assert select.select([fd], [], [], 0)[0] == []
    assert chip.violations == []
    adc.close()


def test_json_log_lines_are_strict_json() -> None:
    import json
    import logging

    from firmware_bridge.cli import JsonFormatter

    rec = logging.LogRecord("qolo", logging.INFO, __file__, 1, "x %s", ("y",), None)
    rec.fields = {"event": "summary", "jitter": float("nan"), "n": 3}
    d = json.loads(JsonFormatter().format(rec))
    assert d["message"] == "x y" and d["jitter"] is None and d["n"] == 3


class TestAds1256Contract(AdcSourceContract):
    """The seam's contract on the driver over the chip model (set up, scanned by hand)."""

    CHANNELS = tuple(VEHICLE.channels)
    FIGURE_KEYS = frozenset({"scans", "samples", "drdy_timeouts", "unsettled",
                             "sample_rate_hz"})
    FIGURES_AFTER: ClassVar[Mapping[str, float]] = {"scans": 2, "samples": 2, "drdy_timeouts": 0, "unsettled": 0}

    def make(self) -> Ads1256Adc:
        adc, chip = make()
        chip.inputs_mv[:7] = [500.0 + 10 * i for i in range(7)]
        adc.setup()
        return adc

    def take_samples(self, src: AdcSource) -> int:
        assert isinstance(src, Ads1256Adc)
        assert src.scan() is not None and src.scan() is not None
        return src.read(2**62).t_ns  # type: ignore[union-attr]

    def released(self, src: AdcSource) -> bool:
        assert isinstance(src, Ads1256Adc)
        return bool(src._spi.closed and src._gpio.released)


def test_the_sample_rate_is_the_published_samples_mean_rate() -> None:
    adc, chip = make()
    adc.setup()
    times = []
    for _ in range(5):
        chip.advance(1_000_000)
        s = adc.scan()
        assert s is not None
        times.append(s.t_ns)
    assert adc.figures()["sample_rate_hz"] == 4 * 1e9 / (times[-1] - times[0])


def test_close_stops_the_scanning_thread_then_releases_the_device() -> None:
    adc, _ = make()
    adc.setup()
    adc.start()
    with adc:
        assert adc._thread is not None and adc._thread.is_alive()
    assert adc._thread is None and adc._spi.closed and adc._gpio.released
    adc.close()  # the second close: nothing joined or released again
    assert adc.closed


def test_a_vehicle_without_an_ads1256_section_is_bad_input() -> None:
    from firmware_bridge.adc import AdcOptions
    from firmware_bridge.clock import SimClock
    from firmware_bridge.errors import ConfigError

    bare = VEHICLE.model_copy(update={"adc_driver": VEHICLE.adc_driver.model_copy(
        update={"ads1256": None})})
    with pytest.raises(ConfigError, match=r"^v\.yaml: adc_driver\.ads1256: missing"):
        Ads1256Adc.from_options(AdcOptions(bare, "v.yaml", SimClock()))


def test_from_options_opens_the_vehicle_files_board() -> None:
    """Without spidev/gpiod or the device here: the one-line AdcError of open_device."""
    from firmware_bridge.adc import AdcOptions
    from firmware_bridge.clock import SimClock

    with pytest.raises(AdcError) as err:
        Ads1256Adc.from_options(AdcOptions(VEHICLE, "qolo", SimClock()))
    assert "\n" not in str(err.value) and str(err.value).startswith("ads1256: ")


class _SlowSpi(FakeSpiDev):
    """An SPI whose every transaction takes one conversion period longer (a driver thread
    preempted between its commands)."""

    def writebytes(self, data: list[int]) -> None:
        self.chip.advance(round(1e9 / self.chip.rate))
        super().writebytes(data)


def test_a_slow_driver_never_reads_a_mix_of_two_channels() -> None:
    chip = Ads1256Model(vref_mv=CFG.vref_mv, sclk_hz=CFG.spi_max_speed_hz)
    adc = Ads1256Adc(CFG, VEHICLE.channels, _SlowSpi(chip),
                     FakeLineRequest(chip, CFG.drdy_line, CFG.cs_line, CFG.reset_line),
                     Value.INACTIVE, Value.ACTIVE, lambda: chip.t_ns, chip.advance)
    chip.inputs_mv[:7] = [100.0, 4000.0, 100.0, 4000.0, 100.0, 4000.0, 100.0]
    adc.setup()
    mixed_at_setup = chip.mixed      # the set-up's own MUX write: discarded data
    s = adc.scan()
    assert s is not None
    lsb = 5000.0 / 0x7FFFFF
    for got, want in zip(s.values, chip.inputs_mv[:7], strict=True):
        assert abs(got - want) <= lsb / 2 + 1e-12
    assert chip.mixed == mixed_at_setup
