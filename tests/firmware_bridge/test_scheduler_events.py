"""Scheduler event tasks: their own deadlines in simulated time (exact, ordered with the
periodic tasks), a readable descriptor served at once (simulated time: at the time of
the call that made it readable; wall clock: between and before deadlines)."""

from __future__ import annotations

import os
import threading
import time

import pytest

from firmware_bridge.clock import NS_PER_S, SimClock, WallClock
from firmware_bridge.scheduler import Scheduler

MS = 1_000_000


def test_an_event_task_runs_at_the_deadlines_it_gives_in_order_with_periodic_tasks() -> None:
    sched = Scheduler(SimClock())
    times = [0, 3 * MS, 4 * MS, 4 * MS + 1, 10 * MS]
    log: list[tuple[str, int]] = []

    def after(t: int) -> int | None:
        return next((x for x in times if x > t), None)

    sched.add_event_task("event", lambda t: log.append(("event", t)), after, rate_hz=150,
                         order=20)
    sched.add_task("tick", 500, lambda t: log.append(("tick", t)), order=30)
    sched.run(12 * MS)
    events = [t for n, t in log if n == "event"]
    assert events == times          # asked at add time with now - 1: the one at 0 runs
    # at one instant by order: the event (20) before the tick (30) at 0, 4 and 10 ms
    for t in (0, 4 * MS, 10 * MS):
        assert log.index(("event", t)) < log.index(("tick", t))
    st = sched.stats()["event"]
    assert st.calls == 5 and st.jitter_max_ns == 0 and st.overruns == 0 and st.rate_hz == 150


def test_an_event_task_without_a_deadline_sleeps_and_a_bad_deadline_is_refused() -> None:
    sched = Scheduler(SimClock())
    sched.add_event_task("never", lambda t: None, lambda t: None, rate_hz=1)
    sched.add_task("tick", 100, lambda t: None)
    sched.run(NS_PER_S)
    assert sched.stats()["never"].calls == 0 and sched.stats()["tick"].calls == 100
    bad = Scheduler(SimClock())
    bad.add_event_task("same", lambda t: None, lambda t: t + 1 if t < 0 else t, rate_hz=1)
    with pytest.raises(RuntimeError, match=r"'same': next deadline 0 ns is not after its call"):
        bad.run(NS_PER_S)
    with pytest.raises(ValueError, match="already added"):
        bad.add_event_task("same", lambda t: None, lambda t: None, rate_hz=1)
    with pytest.raises(ValueError, match="rate_hz"):
        bad.add_event_task("other", lambda t: None, lambda t: None, rate_hz=0)


def test_in_simulated_time_a_descriptor_is_served_at_the_time_of_the_call_that_wrote() -> None:
    r, w = os.pipe()
    os.set_blocking(r, False)
    sched = Scheduler(SimClock())
    got: list[int] = []

    def on_data(t: int) -> None:
        got.append(t)
        os.read(r, 64)

    sched.add_event_task("rx", on_data, lambda t: None, rate_hz=1000, fd=r, order=20)
    sched.add_task("tx", 300, lambda t: os.write(w, b"x") if t % (10 * MS) else None, order=5)
    try:
        sched.run(20 * MS)
    finally:
        os.close(r)
        os.close(w)
    tx = [(k * NS_PER_S) // 300 for k in range(6)]
    assert got == [t for t in tx if t % (10 * MS)]


@pytest.mark.wallclock
def test_on_a_wall_clock_a_readable_descriptor_wakes_the_loop_between_deadlines() -> None:
    """A datagram-like write at a random instant is served well before the next 50 ms
    tick (select, not the tick), and the ticks keep their grid."""
    r, w = os.pipe()
    os.set_blocking(r, False)
    clock = WallClock(200_000)
    sched = Scheduler(clock)
    got: list[int] = []
    written: list[int] = []

    def on_data(t: int) -> None:
        got.append(t)
        os.read(r, 64)

    def writer() -> None:
        for delay_s in (0.013, 0.031, 0.052):
            time.sleep(delay_s)
            written.append(clock.now_ns())
            os.write(w, b"x")

    sched.add_event_task("rx", on_data, lambda t: None, rate_hz=100, fd=r, order=20)
    sched.add_task("tick", 20, lambda t: None, order=30)
    th = threading.Thread(target=writer)
    th.start()
    try:
        sched.run(300 * MS)
    finally:
        th.join()
        os.close(r)
        os.close(w)
    assert len(got) == len(written) == 3
    waits = [g - s for g, s in zip(got, written, strict=True)]
    assert all(0 <= x < 20 * MS for x in waits), waits    # far inside the 50 ms tick
    tick = sched.stats()["tick"]
    # the clock started as the tasks were added: ticks at 50 .. 250 ms
    assert tick.calls == 5 and tick.overruns == 0
