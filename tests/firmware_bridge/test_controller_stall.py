"""A controller that lost time (its process stopped or starved) latches
``CONTROLLER_STALLED`` on its first step after the gap, instead of carrying on with
stale state; a gap within ``motion.stall_s`` is no stall. The bound is restated."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.clock import SimClock
from firmware_bridge.config import load_vehicle_and_profile
from firmware_bridge.faults import FaultKind
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig
from tests.support.link_contract import rider_adc

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")
STALL_S = 0.05
NS = 1_000_000_000


def test_restated_stall_bound_is_the_vehicle_files() -> None:
    assert VEHICLE.motion.stall_s == STALL_S


def _driving() -> tuple[Rig, Scheduler]:
    sched = Scheduler(SimClock())
    rig = Rig(VEHICLE, PROFILE, rider_adc(VEHICLE, (1.2, 9.0), 0.6, 4.0), sched)
    rig.add_tasks()
    sched.run(round(3.0 * NS))
    assert rig.controller.state == S.DRIVING and not rig.controller.fault_latched
    return rig, sched


@settings(max_examples=12, deadline=None)
@given(gap_s=st.floats(STALL_S + 1e-6, 30.0), intent_first=st.booleans())
def test_a_step_after_a_gap_longer_than_the_bound_latches_stalled(gap_s: float,
                                                                  intent_first: bool) -> None:
    rig, sched = _driving()
    c = rig.controller
    try:
        t = sched.clock.now_ns() + round(gap_s * NS)
        if intent_first:  # the intent step comes first after the gap: it sees it too
            c.intent_step(c.sample, t)
        else:
            c.motion_task(t)
        cause = c.fault_cause
        assert c.fault_latched and cause is not None
        assert cause.kind is FaultKind.CONTROLLER_STALLED and cause.bound == STALL_S
        assert cause.value is not None and cause.value >= gap_s - 0.002 - 1e-9
        assert c.state == S.FAULT
    finally:
        rig.shutdown(sched.clock.now_ns())


@settings(max_examples=8, deadline=None)
@given(gap_s=st.floats(0.0, STALL_S))
def test_a_gap_within_the_bound_is_no_stall(gap_s: float) -> None:
    rig, sched = _driving()
    c = rig.controller
    try:
        c.motion_task(sched.clock.now_ns() + round(gap_s * NS) - 2_000_000)
        cause = c.fault_cause
        assert cause is None or cause.kind is not FaultKind.CONTROLLER_STALLED
    finally:
        rig.shutdown(sched.clock.now_ns())
