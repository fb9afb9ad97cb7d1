"""Stimulus calibration through the emulated loop recovers a known gain and offset error
and refuses open, shorted and non-linear channels; the chain then writes the codes that
make scripted millivolts arrive."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.config import load_vehicle
from hil.dut.pins.calibrate import calibrate_emulated, fit_channel
from hil.dut.pins.chain import DacChain
from hil.sim.pins.analog import PinFault
from hil.sim.pins.config import (
    AnalogPathConfig,
    CalibrationParams,
    ChannelAnalog,
    StimulusParams,
)

ROOT = Path(__file__).resolve().parents[4]
VEHICLE = load_vehicle(ROOT / "scenarios/process/vehicles/qolo_process.yaml")
#: the error put into fsr2's path (AIN1), and how closely the fit must find it
GAIN, OFFSET_MV = 1.02, -7.5
GAIN_TOL, OFFSET_TOL_MV = 1e-3, 0.1
RAIL_MV = 5000.0


@pytest.mark.wallclock
def test_recovers_a_known_gain_and_offset() -> None:
    params = StimulusParams(analog=AnalogPathConfig(
        channels={1: ChannelAnalog(gain=GAIN, offset_mv=OFFSET_MV)}))
    fits = {f.channel: f for f in calibrate_emulated(VEHICLE, params, "test")}
    assert all(f.refused is None for f in fits.values())
    assert fits["fsr2"].gain == pytest.approx(GAIN, abs=GAIN_TOL)
    assert fits["fsr2"].offset_mv == pytest.approx(OFFSET_MV, abs=OFFSET_TOL_MV)
    assert fits["fsr1"].gain == pytest.approx(1.0, abs=GAIN_TOL)
    # applied: the chain writes the code whose output through the fitted path is scripted
    corrected = params.model_copy(update={"correction": {c: f.correction
                                                         for c, f in fits.items()}})
    chain = DacChain(VEHICLE, corrected, "test")
    try:
        scripted = np.array([1000.0, 2000.0, 500.0, 0.0, 0.0, 0.0, 0.0])[:len(VEHICLE.channels)]
        code = chain.codes_of(scripted)[1]      # fsr2 drives DAC output 1
        pin = GAIN * chain.dac.mv_of_code(code) + OFFSET_MV
        assert pin == pytest.approx(2000.0, abs=chain.dac.mv_of_code(1) * GAIN)
    finally:
        chain.close()


@pytest.mark.wallclock
@pytest.mark.parametrize("fault,why", [
    (PinFault.OPEN, "open"), (PinFault.SHORT_REFERENCE, "reference"),
    (PinFault.SHORT_GROUND, "ground")])
def test_refuses_a_faulty_channel(fault: PinFault, why: str) -> None:
    fits = {f.channel: f for f in calibrate_emulated(VEHICLE, StimulusParams(), "test",
                                                      {"fsr3": fault})}
    assert fits["fsr3"].refused is not None and why in fits["fsr3"].refused
    assert fits["fsr2"].refused is None


@pytest.mark.wallclock
def test_refuses_a_saturating_channel_as_not_linear() -> None:
    # fsr4's buffer (AIN3) swings to 3 V only: its top levels flatten, the line does not fit
    params = StimulusParams(analog=AnalogPathConfig(
        channels={3: ChannelAnalog(swing_max_mv=3000.0)}))
    fits = {f.channel: f for f in calibrate_emulated(VEHICLE, params, "test")}
    assert fits["fsr4"].refused is not None and "not linear" in fits["fsr4"].refused
    assert fits["fsr3"].refused is None


def test_fit_rules_on_their_own() -> None:
    cal = CalibrationParams()
    x = [250.0, 1000.0, 2000.0, 3000.0]
    assert fit_channel("a", x, [v * 1.01 + 2 for v in x], cal, RAIL_MV).refused is None
    assert "ground" in fit_channel("a", x, [0.01] * 4, cal, RAIL_MV).refused
    assert "rail" in fit_channel("a", x, [RAIL_MV] * 4, cal, RAIL_MV).refused
    bent = [v + (40.0 if v == 1000.0 else 0.0) for v in x]
    assert "not linear" in fit_channel("a", x, bent, cal, RAIL_MV).refused
