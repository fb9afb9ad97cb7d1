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
from firmware_bridge.safety import FaultLatch, LinkWatchdog

HEARTBEAT_TIMEOUT_S = 0.25
FEEDBACK_TIMEOUT_S = 0.05
NODE_LEFT, NODE_RIGHT = 0, 1
CLOSED_LOOP = 8               # ODrive AxisState.CLOSED_LOOP_CONTROL
MOTION_HZ = 500
NS = 1_000_000_000
TICK_NS = NS // MOTION_HZ
HB_NS = round(HEARTBEAT_TIMEOUT_S * NS)
FB_NS = round(FEEDBACK_TIMEOUT_S * NS)

VEHICLE = load_vehicle("qolo")


@dataclass
class Status:
    heartbeat_t_ns: int | None = 0
    encoder_t_ns: int | None = 0
    axis_error: int = 0
    axis_state: int = CLOSED_LOOP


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
    ("heartbeat_t_ns", HB_NS, "heartbeat"), ("encoder_t_ns", FB_NS, "feedback")])
def test_timeout_at_bound_plus_minus_one_tick(side, field, bound_ns, word) -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    node = NODE_LEFT if side == "left" else NODE_RIGHT
    last = 1_000 * TICK_NS
    ages = range(0, 2 * bound_ns + 1, TICK_NS // 4)
    assert max(ages) > bound_ns  # the sweep passes the bound
    for age in [*ages, bound_ns - TICK_NS, bound_ns, bound_ns + 1, bound_ns + TICK_NS]:
        fresh = Status(heartbeat_t_ns=last + age, encoder_t_ns=last + age)
        stale = Status(heartbeat_t_ns=last + age, encoder_t_ns=last + age)
        setattr(stale, field, last)
        left, right = (stale, fresh) if side == "left" else (fresh, stale)
        cause = wd.check(last + age, left, right)
        if age <= bound_ns:
            assert cause is None, age
        else:
            assert cause == f"drive {side} (node {node}) {word} missing for {age / NS:.2f} s"


def test_cause_text_example() -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    cause = wd.check(300_000_000, Status(heartbeat_t_ns=0, encoder_t_ns=300_000_000), Status(
        heartbeat_t_ns=300_000_000, encoder_t_ns=300_000_000))
    assert cause == "drive left (node 0) heartbeat missing for 0.30 s"


def test_never_heard_counts_from_start() -> None:
    wd = LinkWatchdog.from_config(VEHICLE, start_ns=5 * NS)
    never = Status(heartbeat_t_ns=None, encoder_t_ns=None)
    assert wd.check(5 * NS + FB_NS, never, Status(5 * NS, 5 * NS)) is None
    assert "feedback missing" in (wd.check(5 * NS + FB_NS + 1, never, Status(5 * NS, 5 * NS))
                                  or "")
    wd.restart(9 * NS)
    assert wd.check(9 * NS + FB_NS, never, Status(9 * NS, 9 * NS)) is None


def test_drive_error_state_and_bus() -> None:
    wd = LinkWatchdog.from_config(VEHICLE)
    ok = Status()
    assert wd.check(0, Status(axis_error=0x40), ok) == (
        "drive left (node 0) in error: axis_error 0x00000040")
    assert "drive right (node 1) not running: axis_state 1" in (
        wd.check(0, ok, Status(axis_state=1)) or "")
    assert wd.check(0, ok, ok, send_failures=1) == "CAN send failed (1 since the last check)"
    assert wd.check(0, ok, ok, bus_off=True) == "CAN bus-off"
    assert wd.check(0, ok, ok, error_passive=True) == "CAN bus error-passive"
    assert wd.check(0, ok, ok, send_failures=0, bus_off=False, error_passive=False) is None


# --- FaultLatch -------------------------------------------------------------

op = st.one_of(
    st.tuples(st.just("trip"), st.sampled_from(["a", "b"])),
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
    latch.trip("drive left (node 0) heartbeat missing for 0.30 s", 7)
    assert latch.t_ns == 7
    assert not latch.request_reset(8, neutral=False, fault_active=False)   # leaning
    assert not latch.request_reset(9, neutral=True, fault_active=True)     # fault still there
    assert latch.latched                                                   # neutral alone: no
    assert latch.request_reset(10, neutral=True, fault_active=False)
    assert not latch.latched and latch.cause is None and latch.t_ns is None
