"""The stimulus calibration read back through the program (its ADC debug frames): the
emulated run recovers a known gain and offset error, agrees with the in-process fit and
refuses open and shorted channels with their reason; bad combinations are refused in
one line."""

from __future__ import annotations

from pathlib import Path

import can
import pytest
import yaml

from firmware_bridge.can.adc_debug import build_adc_debug_frames
from firmware_bridge.config import load_vehicle
from hil.cli.main import main as hil_main
from hil.dut.adc_readback import AdcReadback, ReadSample
from hil.dut.pins.calibrate import calibrate_emulated
from hil.dut.pins.readback import (
    ReadbackError,
    calibrate_program_emulated,
    measure_through_program,
)
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import AnalogPathConfig, CalibrationParams, ChannelAnalog, StimulusParams

ROOT = Path(__file__).resolve().parents[4]
BASE = ROOT / "scenarios/process/vehicles/qolo_process.yaml"
#: the error put into fsr2's path (AIN1) and into every other input, and how closely
#: the fit through the program must find it (its debug frames carry 0.25 mV steps)
GAIN, OFFSET_MV = 1.02, -7.5
OTHER_GAIN, OTHER_OFFSET_MV = 0.985, 12.0
GAIN_TOL, OFFSET_TOL_MV = 1e-3, 0.5
#: the through-the-program fit and the in-process fit agree this closely
AGREE_GAIN, AGREE_OFFSET_MV = 1e-3, 0.5
DEBUG_PERIOD_NS = 10_000_000
#: the debug frames' 3 frames per 10 ms beside the drives and the status (udp_multicast)
BUS_LOAD_MAX = 0.45


def _debug_vehicle(tmp_path: Path, period_ns: int | None = DEBUG_PERIOD_NS) -> Path:
    data = yaml.safe_load(BASE.read_text(encoding="utf-8"))
    if period_ns is not None:
        data["status"].update(adc_debug_period_ns=period_ns, bus_load_max=BUS_LOAD_MAX)
    data["nominal_profile"] = str(BASE.with_name(data["nominal_profile"]))
    p = tmp_path / "debug_vehicle.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


@pytest.mark.wallclock
def test_through_the_program_recovers_gain_and_offset_and_refuses_faulty_channels(
        tmp_path: Path) -> None:
    vpath = _debug_vehicle(tmp_path)
    vehicle = load_vehicle(vpath)
    params = StimulusParams(
        analog=AnalogPathConfig(default=ChannelAnalog(gain=OTHER_GAIN, offset_mv=OTHER_OFFSET_MV),
                                channels={1: ChannelAnalog(gain=GAIN, offset_mv=OFFSET_MV)}),
        calibration=CalibrationParams(scans_per_level=8))
    faults = {"fsr4": PinFault.OPEN, "thumb_right": PinFault.SHORT_GROUND}
    log = tmp_path / "controller.log"
    fits = {f.channel: f for f in calibrate_program_emulated(vehicle, params, str(vpath),
                                                              faults, log)}
    assert "ads1256: set up" in log.read_text(encoding="utf-8")   # the program's own driver
    assert fits["fsr4"].refused is not None and "open" in fits["fsr4"].refused
    assert fits["thumb_right"].refused is not None and "ground" in fits["thumb_right"].refused
    assert fits["fsr2"].refused is None
    assert fits["fsr2"].gain == pytest.approx(GAIN, abs=GAIN_TOL)
    assert fits["fsr2"].offset_mv == pytest.approx(OFFSET_MV, abs=OFFSET_TOL_MV)
    for ch in ("fsr1", "fsr3", "fsr5", "thumb_left"):
        assert fits[ch].refused is None
        assert fits[ch].gain == pytest.approx(OTHER_GAIN, abs=GAIN_TOL)
        assert fits[ch].offset_mv == pytest.approx(OTHER_OFFSET_MV, abs=OFFSET_TOL_MV)
    inproc = {f.channel: f for f in calibrate_emulated(vehicle, params, str(vpath), faults)}
    for ch, f in fits.items():
        assert (f.refused is None) == (inproc[ch].refused is None), ch
        if f.refused is None:
            assert f.gain == pytest.approx(inproc[ch].gain, abs=AGREE_GAIN)
            assert f.offset_mv == pytest.approx(inproc[ch].offset_mv, abs=AGREE_OFFSET_MV)


class _Program:
    """A readback whose program answers each look with one new sample: the first ones
    after a step still of the level before it (converted before the step)."""

    STALE = 2   # one is taken as the step's starting point, one is dropped

    def __init__(self) -> None:
        self.frames = 0
        self._samples: list[ReadSample] = []
        self.old = self.new = 0.0
        self.stale = 0

    @property
    def samples(self) -> list[ReadSample]:
        mv = self.old if self.stale else self.new
        self.stale = max(self.stale - 1, 0)
        self._samples.append(ReadSample(float(len(self._samples)), (mv * 1.01 + 2.0,) * 7))
        return self._samples

    def write(self, level: float) -> list[float]:
        self.old, self.new, self.stale = self.new, level, self.STALE
        return [level] * 7


def test_each_reading_is_a_debug_sample_taken_after_the_step() -> None:
    prog = _Program()
    cal = CalibrationParams(levels_mv=[1000.0, 2000.0, 3000.0], scans_per_level=3,
                            settle_s=0.001)
    fits = measure_through_program(prog, prog.write, [f"c{k}" for k in range(7)],  # type: ignore[arg-type]
                                   cal, 5000.0, alive=lambda: None)
    assert fits[0].gain == pytest.approx(1.01) and fits[0].offset_mv == pytest.approx(2.0)
    assert fits[0].max_residual_mv == pytest.approx(0.0, abs=1e-9)


def test_no_debug_frame_or_a_dead_program_is_one_error() -> None:
    cal = CalibrationParams(readback_timeout_s=0.05)
    with pytest.raises(ReadbackError, match=r"no ADC debug frame \(0x7E2\) within 0.05 s"):
        measure_through_program(AdcReadback(7), lambda lv: [lv] * 7, ["a"] * 7, cal, 5000.0,
                                alive=lambda: None)
    with pytest.raises(ReadbackError, match="exited with code 1"):
        measure_through_program(AdcReadback(7), lambda lv: [lv] * 7, ["a"] * 7, cal, 5000.0,
                                alive=lambda: "the program exited with code 1")


def test_an_incomplete_sample_is_dropped_and_other_ids_ignored() -> None:
    rb = AdcReadback(7)
    frames = build_adc_debug_frames([1.0] * 7, 3, 0)
    for f in frames[:2]:        # group 2 lost
        rb.on_message_received(f)
    rb.on_message_received(can.Message(arbitration_id=0x7E0, data=bytes(8)))
    for f in build_adc_debug_frames([2.0] * 7, 4, 0):
        rb.on_message_received(f)
    assert [s.values_mv for s in rb.samples] == [(2.0,) * 7]
    assert (rb.incomplete, rb.frames) == (1, 5)


@pytest.mark.parametrize(("extra", "why"), [
    ([], "status.adc_debug_period_ns: not set"),
    (["--interface", "virtual"], "--interface: only with --read-back program"),
    (["--read-back", "program", "--channel", "x"], "--channel: only with --interface"),
    (["--read-back", "program", "--interface", "virtual", "--fault", "fsr1=open"],
     "--fault: emulation only"),
])
def test_bad_combinations_are_refused_in_one_line(tmp_path: Path, extra: list[str], why: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    vpath = _debug_vehicle(tmp_path, None if not extra else DEBUG_PERIOD_NS)
    args = ["--read-back", "program"] if not extra else extra
    code = hil_main(["calibrate-stimulus", "--vehicle", str(vpath), "--out",
                     str(tmp_path / "o.yaml"), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert why in err and len(err.strip().splitlines()) == 1
