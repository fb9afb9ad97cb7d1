"""Link watchdog and fault latch (safety stage 6).

Timeouts restated here and checked against the vehicle file; each timeout is
checked at the bound ±1 motion tick; the latch never clears without neutral
and an explicit reset.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.config import load_vehicle
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.safety import FaultLatch, LinkWatchdog

HEARTBEAT_TIMEOUT_S = 0.25
FEEDBACK_TIMEOUT_S = 0.05
NODE_LEFT, NODE_RIGHT = 0, 1
MOTION_HZ = 500
NS = 1_000_000_000
TICK_NS = NS // MOTION_HZ
HB_NS = round(HEARTBEAT_TIMEOUT_S * NS)
FB_NS = round(FEEDBACK_TIMEOUT_S * NS)

VEHICLE = load_vehicle("qolo")


@dataclass
class Status:
    """Protocol-neutral drive status (what DriveFeedback gives the watchdog)."""

    heartbeat_t_ns: int | None = 0
    feedback_t_ns: int | None = 0
    running: bool = True
    faulted: bool = False
    error_code: int = 0
    error_name: str = ""


@pytest.mark.parametrize("name", ["qolo", "qolo_row8", "qolo_matrix"])
def test_vehicle_file_agrees(name: str) -> None:
    d = load_vehicle(name).drive
    assert (d.heartbeat_timeout_s, d.feedback_timeout_s) == (
        HEARTBEAT_TIMEOUT_S, FEEDBACK_TIMEOUT_S)
    assert (d.node_ids.left, d.node_ids.right) == (NODE_LEFT, NODE_RIGHT)
    assert d.protocol == "odrive_can_simple"


def test_healthy_link() -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    assert wd.check(10 * TICK_NS, Status(), Status()) is None


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("field,bound_ns,word", [
    ("heartbeat_t_ns", HB_NS, FaultKind.DRIVE_HEARTBEAT_MISSING),
    ("feedback_t_ns", FB_NS, FaultKind.DRIVE_FEEDBACK_MISSING)])
def test_timeout_at_bound_plus_minus_one_tick(side, field, bound_ns, word) -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    node = NODE_LEFT if side == "left" else NODE_RIGHT
    last = 1_000 * TICK_NS
    ages = range(0, 2 * bound_ns + 1, TICK_NS // 4)
    assert max(ages) > bound_ns  # the sweep passes the bound
    for age in [*ages, bound_ns - TICK_NS, bound_ns, bound_ns + 1, bound_ns + TICK_NS]:
        fresh = Status(heartbeat_t_ns=last + age, feedback_t_ns=last + age)
        stale = Status(heartbeat_t_ns=last + age, feedback_t_ns=last + age)
        setattr(stale, field, last)
        left, right = (stale, fresh) if side == "left" else (fresh, stale)
        cause = wd.check(last + age, left, right)
        if age <= bound_ns:
            assert cause is None, age
        else:
            assert cause is not None and cause.kind is word, age
            assert (cause.subject, cause.unit, cause.detail) == (side, "s", f"node {node}")
            assert cause.value == age / NS and cause.bound == bound_ns / NS


def test_cause_example() -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    cause = wd.check(300_000_000, Status(heartbeat_t_ns=0, feedback_t_ns=300_000_000), Status(
        heartbeat_t_ns=300_000_000, feedback_t_ns=300_000_000))
    assert cause == FaultCause(FaultKind.DRIVE_HEARTBEAT_MISSING, "left", 0.3, HEARTBEAT_TIMEOUT_S,
                               "s", "node 0")
    assert str(cause) == "drive heartbeat missing: left, value 0.3 s (bound 0.25 s), node 0"


def test_never_heard_counts_from_start() -> None:
    wd = LinkWatchdog.from_config(VEHICLE, start_ns=5 * NS)
    never = Status(heartbeat_t_ns=None, feedback_t_ns=None)
    assert wd.check(5 * NS + FB_NS, never, Status(5 * NS, 5 * NS)) is None
    cause = wd.check(5 * NS + FB_NS + 1, never, Status(5 * NS, 5 * NS))
    assert cause is not None and cause.kind is FaultKind.DRIVE_FEEDBACK_MISSING
    wd.restart(9 * NS)
    assert wd.check(9 * NS + FB_NS, never, Status(9 * NS, 9 * NS)) is None


def test_drive_error_state_and_bus() -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    ok = Status()
    err = wd.check(0, Status(faulted=True, error_code=0x40, error_name="MISSING_INPUT"), ok)
    assert err is not None and (err.kind, err.subject, err.value) == (
        FaultKind.DRIVE_ERROR, "left", 0x40)
    assert err.detail == "node 0, error 0x00000040 (MISSING_INPUT)"
    idle = wd.check(0, ok, Status(running=False))
    assert idle is not None and (idle.kind, idle.subject, idle.detail) == (
        FaultKind.DRIVE_NOT_RUNNING, "right", "node 1")
    # a fault comes before not running (a drive in error is also idle)
    both = wd.check(0, Status(running=False, faulted=True, error_code=1), ok)
    assert both is not None and both.kind is FaultKind.DRIVE_ERROR
    sent = wd.check(0, ok, ok, send_failures=1)
    assert sent is not None and (sent.kind, sent.subject, sent.value) == (
        FaultKind.CAN_SEND_FAILED, "bus", 1.0)
    off = wd.check(0, ok, ok, bus_off=True, error_passive=True)
    assert off is not None and off.kind is FaultKind.CAN_BUS_OFF  # the worse first
    passive = wd.check(0, ok, ok, error_passive=True)
    assert passive is not None and passive.kind is FaultKind.CAN_ERROR_PASSIVE
    assert wd.check(0, ok, ok, send_failures=0, bus_off=False, error_passive=False) is None


# --- FaultLatch -------------------------------------------------------------

op = st.one_of(
    st.tuples(st.just("trip"), st.sampled_from([FaultCause(FaultKind.SENSOR_NAN, "fsr1"),
                                                FaultCause(FaultKind.CAN_BUS_OFF, "bus")])),
    st.tuples(st.just("reset"), st.tuples(st.booleans(), st.booleans())),  # neutral, fault
)


@given(st.lists(op, max_size=60))
def test_latch_never_clears_without_neutral_and_reset(ops) -> None:
    latch = FaultLatch()
    latched, cause, t = False, None, 0
    for kind, arg in ops:
        t += TICK_NS
        if kind == "trip":
            latch.trip(arg, t)
            if not latched:
                latched, cause = True, arg
        else:
            neutral, fault = arg
            clear = latch.request_reset(t, neutral=neutral, fault_active=fault)
            if latched and neutral and not fault:
                latched, cause = False, None
            assert clear == (not latched)
        assert latch.latched == latched
        assert latch.cause == cause  # the first cause is kept while latched


def test_refused_reset_is_not_remembered() -> None:
    latch = FaultLatch()
    latch.trip(FaultCause(FaultKind.DRIVE_HEARTBEAT_MISSING, "left", 0.3, 0.25, "s"), 7)
    assert latch.t_ns == 7
    assert not latch.request_reset(8, neutral=False, fault_active=False)   # leaning
    assert not latch.request_reset(9, neutral=True, fault_active=True)     # fault still there
    assert latch.latched                                                   # neutral alone: no
    assert latch.request_reset(10, neutral=True, fault_active=False)
    assert not latch.latched and latch.cause is None and latch.t_ns is None
