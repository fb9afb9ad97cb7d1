"""A run against its own capture (``hil check-log --scenario``): the verdicts agree
check by check, the capture's time origin is the controller's first frame, ticks
timed on the wire are grouped as the run grouped them, and what a capture cannot
judge is said, with why. (Every shipped scenario's own capture is compared with its
run by the scenario plugin, ``hil.run.pytest_plugin``.)"""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

from firmware_bridge.can.status import STATUS_FRAME_ID
from firmware_bridge.config import load_vehicle
from hil.capture.agreement import NOT_FROM_A_CAPTURE, check_own_capture, compare_verdicts
from hil.capture.decode import _ticks, decode_capture
from hil.capture.status_frames import default_decoder
from hil.record.results import CheckResult
from hil.run.runner import RunOptions, run_scenario_file
from hil.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[3]
SCENARIO = REPO / "scenarios/postures/turn_left.yaml"
VEHICLE = load_vehicle("qolo")


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[CheckResult], Path]:
    out = tmp_path_factory.mktemp("own") / "turn_left"
    res = run_scenario_file(SCENARIO, out, RunOptions(trace=False))
    assert res.verdict == "pass", res.failures
    return res.checks, out / "can.blf"


def test_compare_verdicts_sorts_every_check() -> None:
    run = [CheckResult("speed.v_max", "pass", ""), CheckResult("accel.v", "pass", ""),
           CheckResult("golden", "pass", ""), CheckResult("gate.v_ref", "pass", ""),
           CheckResult("stop.fault", "not_run", "needs x"), CheckResult("expect:e", "fail", "")]
    cap = [CheckResult("speed.v_max", "pass", ""), CheckResult("accel.v", "fail", "step"),
           CheckResult("gate.v_ref", "not_run", "could not run: needs signal v_ref_mps"),
           CheckResult("expect:e", "fail", "")]
    a = compare_verdicts("x", run, cap)
    assert a.agree == ("speed.v_max", "expect:e")
    assert a.disagree == (("accel.v", "pass", "fail"),) and not a.ok
    assert a.cannot_judge == {"golden": NOT_FROM_A_CAPTURE["golden"],
                              "gate.v_ref": "could not run: needs signal v_ref_mps"}
    assert a.run_not_judged == ("stop.fault",)
    assert "accel.v (run pass, capture fail)" in a.summary()


def test_a_runs_own_capture_agrees(run: tuple[list[CheckResult], Path]) -> None:
    checks, log = run
    a = check_own_capture(load_scenario(SCENARIO), checks, log)
    assert a.ok, a.summary()
    assert len(a.agree) >= 15 and "watchdog.reaction" in a.agree   # the faults are known
    assert set(a.cannot_judge) == {"golden", "gate.v_ref", "stop.distance"}


def _rewrite(src: Path, dst: Path, edit: object) -> Path:
    with can.LogReader(str(src)) as reader:
        msgs = list(reader)
    with can.Logger(str(dst)) as log:
        for m in edit(msgs):   # type: ignore[operator]
            log.on_message_received(m)
    return dst


def test_an_edited_capture_disagrees(run: tuple[list[CheckResult], Path],
                                     tmp_path: Path) -> None:
    """The comparison bites: one Set_Input_Vel frame dropped mid-run (a tick with one
    command) makes the capture fail cycle.frames, which the run passed."""
    checks, log = run
    drop_at = 3.0

    def edit(msgs: list[can.Message]) -> list[can.Message]:
        t0 = msgs[0].timestamp
        k = next(i for i, m in enumerate(msgs)
                 if m.timestamp - t0 >= drop_at and m.arbitration_id & 0x1F == 0x00D)
        return msgs[:k] + msgs[k + 1:]
    edited = _rewrite(log, tmp_path / "edited.blf", edit)
    a = check_own_capture(load_scenario(SCENARIO), checks, edited)
    assert ("cycle.frames", "pass", "fail") in a.disagree, a.summary()


def test_run_time_zero_is_the_controllers_first_status_frame(
        run: tuple[list[CheckResult], Path], tmp_path: Path) -> None:
    """Frames before the controller's first one (a drive's heartbeats while the program
    starts, as process mode logs them) do not move the capture's times."""
    _, log = run

    def edit(msgs: list[can.Message]) -> list[can.Message]:
        t0 = msgs[0].timestamp
        early = [can.Message(timestamp=t0 - 0.5 + 0.1 * i, arbitration_id=0x001,
                             is_extended_id=False, data=bytes(8)) for i in range(5)]
        return early + msgs
    shifted = _rewrite(log, tmp_path / "early.blf", edit)
    status = default_decoder()
    a = decode_capture(log, VEHICLE, status=status)
    b = decode_capture(shifted, VEHICLE, status=status)
    assert b.origin_s == pytest.approx(0.5, abs=1e-6) and a.origin_s == 0.0
    np.testing.assert_allclose(b.signals.columns["t_s"], a.signals.columns["t_s"], atol=2e-6)
    np.testing.assert_array_equal(b.signals.columns["state"], a.signals.columns["state"])
    with can.LogReader(str(log)) as reader:
        first = next(m for m in reader if m.arbitration_id == STATUS_FRAME_ID)
    assert first.timestamp == 0.0   # an in-process log: its first status frame at run time 0


def test_ticks_timed_on_the_wire_group_as_the_run_grouped_them() -> None:
    """Left on time, right 1.2 ms late (more than half a 2 ms period): with the run's
    delivery tolerance one tick, without it two; a later repeat to a drive is the next
    tick even inside the tolerance; two frames to one drive at one instant stay one tick."""
    period = 0.002
    t = np.array([0.0, 0.0012, 0.002, 0.0021])
    side = np.array([0, 1, 0, 1])
    starts, tick_of = _ticks(t, side, period, 0.004)
    assert list(tick_of) == [0, 0, 1, 1] and len(starts) == 2
    _, tick_of = _ticks(t, side, period, 0.0)
    assert list(tick_of) == [0, 1, 1, 2]   # the late right opens a tick the next left joins
    _, tick_of = _ticks(np.array([0.0, 0.0, 0.0]), np.array([0, 1, 0]), period, 0.0)
    assert list(tick_of) == [0, 0, 0]   # a duplicate: cycle.frames counts 2 in the tick


def test_a_fault_that_keeps_frames_off_the_bus_is_not_judged(
        run: tuple[list[CheckResult], Path]) -> None:
    checks, log = run
    scn = load_scenario(REPO / "scenarios/faults/can_send_failure.yaml")
    a = check_own_capture(scn, checks, log)
    assert a.agree == () and a.disagree == ()
    assert all("can_send_failure" in why for why in a.cannot_judge.values())
