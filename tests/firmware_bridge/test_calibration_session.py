"""The guided calibration's steps (pure: a stand-in controller, time as an argument), and
its end: the profile written only when Algorithm 1 accepts the recordings."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firmware_bridge.adc import AdcSample
from firmware_bridge.calibration_run import CalibrationRun, recording_paths
from firmware_bridge.calibration_session import CalibrationSession, posture_of_segment
from firmware_bridge.can.prompt import CalResult, CalStep
from firmware_bridge.config import load_vehicle
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.states import ControllerState as S

VEHICLE = load_vehicle("qolo")
CS = VEHICLE.calibration_session
TICK = 1_000_000_000 // VEHICLE.intent.rate_hz
NEUTRAL = tuple([300.0] * 5 + [100.0, 100.0])


class Stand:
    """What the session reads of a controller, and begin_calibration."""

    def __init__(self) -> None:
        self.state, self.fault_cause, self.sample = S.BOOT, None, None
        self.idle = False

    def begin_calibration(self, t_ns: int, *, idle_drives: bool = False) -> bool:
        self.state, self.idle = S.CALIBRATING, idle_drives
        return True


def run(session: CalibrationSession, c: Stand, until_s: float, t0: int, values) -> int:  # type: ignore[no-untyped-def]
    t = t0
    while t < t0 + until_s * 1e9 and not session.finished:
        c.sample = AdcSample(t, tuple(v + (t // TICK) % 3 * 0.1 for v in values(t)))
        session.after_intent(t, c)
        t += TICK
    return t


def test_the_steps_in_order_with_the_drives_held_idle() -> None:
    c, s = Stand(), CalibrationSession(VEHICLE, 0)
    s.after_intent(0, c)
    assert s.step is CalStep.WAIT_DRIVES
    c.state = S.WAIT_NEUTRAL
    seen = []
    pressed = tuple([1500.0] * 5 + [100.0, 100.0])
    t = run(s, c, CS.settle_s + CS.neutral_s + 0.1, TICK, lambda t: NEUTRAL)
    seen.append(s.step)
    run(s, c, 10 * CS.segment_s + 1, t, lambda t: pressed)
    seen.append(s.step)
    assert c.idle and seen == [CalStep.SWEEP, CalStep.COMPUTING]
    neutral, sweep = s.recordings()
    assert abs(neutral.duration_s - CS.neutral_s) < 0.02
    assert abs(sweep.duration_s - 10 * CS.segment_s) < 0.02
    assert [posture_of_segment(k, 10) for k in range(10)] == [0, 1, 2, 3, 4, 4, 3, 2, 1, 0]


def test_stepping_off_during_the_sweep_ends_the_session() -> None:
    c, s = Stand(), CalibrationSession(VEHICLE, 0)
    c.state = S.WAIT_NEUTRAL
    t = run(s, c, CS.settle_s + CS.neutral_s + 0.1, 0, lambda t: NEUTRAL)
    assert s.step is CalStep.SWEEP
    run(s, c, CS.step_off_s + 0.5, t, lambda t: NEUTRAL)
    assert s.step is CalStep.FAILED and s.result is CalResult.STEPPED_OFF
    assert "stepped off" in s.reason


def test_a_fault_or_a_stop_request_ends_it_and_so_does_a_start_timeout() -> None:
    c, s = Stand(), CalibrationSession(VEHICLE, 0)
    c.state = S.WAIT_NEUTRAL
    run(s, c, 1.0, 0, lambda t: NEUTRAL)
    c.state, c.fault_cause = S.FAULT, FaultCause(FaultKind.SENSOR_NAN, "fsr2")
    s.after_intent(2_000_000_000, c)
    assert s.result is CalResult.FAULT and "fsr2" in s.reason
    c2, s2 = Stand(), CalibrationSession(VEHICLE, 0)
    c2.state, c2.fault_cause = S.FAULT, FaultCause(FaultKind.STOP_REQUESTED, detail="SIGINT")
    s2.after_intent(0, c2)
    assert s2.result is CalResult.INTERRUPTED
    s3 = CalibrationSession(VEHICLE, 0)
    s3.after_intent(round(CS.start_timeout_s * 1e9) + 1, Stand())
    assert s3.result is CalResult.START_TIMEOUT


def test_an_invalid_calibration_keeps_the_previous_profile(tmp_path: Path) -> None:
    out = tmp_path / "carol.yaml"
    out.write_text("# previous\n")
    job = CalibrationRun(VEHICLE, "qolo", out, "carol")
    job.session = s = CalibrationSession(VEHICLE, 0)
    c = Stand()
    c.state = S.WAIT_NEUTRAL
    t = run(s, c, CS.settle_s + CS.neutral_s + 0.1, 0, lambda t: NEUTRAL)
    flat = tuple([1500.0] * 5 + [100.0, 100.0])  # the same press everywhere: no postures
    run(s, c, 10 * CS.segment_s + 1, t, lambda t: flat)
    assert s.step is CalStep.COMPUTING
    ok, text = job.finish(t)
    assert not ok and "calibration invalid" in text and out.read_text() == "# previous\n"
    assert all(p.is_file() for p in recording_paths(out, rejected=True))
    assert not any(p.exists() for p in recording_paths(out))
    assert s.step is CalStep.FAILED and s.result is CalResult.INVALID
    assert np.isfinite(s.recordings()[1].values).all()
