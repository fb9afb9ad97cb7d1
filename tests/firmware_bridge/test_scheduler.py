"""Scheduler: exact integer deadlines, ordering, stop, add during run, stats, clocks."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.clock import NS_PER_S, SimClock, WallClock
from firmware_bridge.scheduler import Scheduler
from tests.support.processes import realtime_here

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

HOUR_NS = 3600 * NS_PER_S
#: SCHED_FIFO priority of the wall-clock runs (as the program's --rt-priority in tests)
RT_PRIORITY = 20


def expected_calls(rate_hz: int, phase_ns: int, until_ns: int) -> int:
    """Deadlines phase + floor(k*1e9/rate) < until, k >= 0 (second specification)."""
    c = until_ns - phase_ns
    if c <= 0:
        return 0
    return (c * rate_hz - 1) // NS_PER_S + 1


def test_one_simulated_hour_exact_counts_and_last_deadlines() -> None:
    sched = Scheduler(SimClock())
    last: dict[str, int] = {}
    sched.add_task("intent", 150, lambda t: last.__setitem__("intent", t), order=20)
    sched.add_task("motion", 500, lambda t: last.__setitem__("motion", t), order=30)
    sched.run(HOUR_NS)
    st_ = sched.stats()
    assert st_["intent"].calls == 540_000
    assert st_["motion"].calls == 1_800_000
    assert last["intent"] == (539_999 * NS_PER_S) // 150 == 3_599_993_333_333
    assert last["motion"] == 1_799_999 * 2_000_000
    assert sched.clock.now_ns() == HOUR_NS
    assert st_["intent"].jitter_max_ns == 0 and st_["motion"].overruns == 0
    # 150 Hz periods alternate 6_666_666 / 6_666_667 ns: never a drifting float
    assert st_["intent"].period_max_ns == 6_666_667
    assert st_["motion"].period_p50_ns == 2_000_000


def test_until_is_exclusive_and_runs_chain() -> None:
    a, b = Scheduler(SimClock()), Scheduler(SimClock())
    got_a: list[int] = []
    got_b: list[int] = []
    a.add_task("t", 3, got_a.append)
    b.add_task("t", 3, got_b.append)
    a.run(NS_PER_S)
    assert got_a == [0, 333_333_333, 666_666_666]  # the deadline at 1 s is not run
    a.run(2 * NS_PER_S)
    b.run(2 * NS_PER_S)
    assert got_a == got_b


def _run_once(seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    sched = Scheduler(SimClock())
    acc = {"x": 0.0}
    out: list[tuple[str, int, float]] = []

    def noisy(name: str):
        def fn(t: int) -> None:
            acc["x"] = acc["x"] * 0.999 + float(rng.normal())
            out.append((name, t, acc["x"]))
        return fn

    sched.add_task("adc", 1000, noisy("adc"), order=0)
    sched.add_task("intent", 150, noisy("intent"), order=20)
    sched.add_task("motion", 500, noisy("motion"), order=30, phase_ns=250_000)
    sched.run(5 * NS_PER_S)
    return pickle.dumps(out)


def test_bit_identical_across_runs() -> None:
    assert _run_once(7) == _run_once(7)
    assert _run_once(7) != _run_once(8)


def test_coincident_deadlines_run_by_order_then_insertion() -> None:
    sched = Scheduler(SimClock())
    log: list[tuple[int, str]] = []
    for name, order in [("c", 30), ("a", 10), ("b", 10), ("z", 0)]:
        sched.add_task(name, 100, lambda t, n=name: log.append((t, n)), order=order)
    sched.add_task("slow", 50, lambda t: log.append((t, "slow")), order=20)
    sched.run(20_000_001)
    at0 = [n for t, n in log if t == 0]
    assert at0 == ["z", "a", "b", "slow", "c"]
    at10 = [n for t, n in log if t == 10_000_000]
    assert at10 == ["z", "a", "b", "c"]
    times = [t for t, _ in log]
    assert times == sorted(times)


def test_stop_from_a_task_and_resume() -> None:
    sched = Scheduler(SimClock())
    seen: list[int] = []

    def fn(t: int) -> None:
        seen.append(t)
        if len(seen) == 5:
            sched.stop()

    sched.add_task("t", 500, fn)
    later: list[int] = []
    sched.add_task("later", 500, later.append, order=1)
    sched.run(NS_PER_S)
    assert seen[-1] == 8_000_000  # the 5th call of "t"; nothing ran after it
    assert later[-1] == 6_000_000
    assert sched.clock.now_ns() == 8_000_000
    assert sched.stats()["t"].calls == 5
    sched.run(12_000_000)  # resumes where it stopped
    assert sched.stats()["t"].calls == 6 and sched.stats()["later"].calls == 6


def test_add_task_during_run_gets_only_future_deadlines() -> None:
    sched = Scheduler(SimClock())
    log: list[tuple[str, int]] = []

    def adder(t: int) -> None:
        log.append(("adder", t))
        if t == 10_000_000:
            sched.add_task("same_order", 100, lambda t: log.append(("same", t)), order=5)
            sched.add_task("lower_order", 100, lambda t: log.append(("low", t)), order=0)

    sched.add_task("adder", 100, adder, order=5)
    sched.run(30_000_000)
    assert ("same", 10_000_000) in log  # same instant, sorts after the running call
    assert ("low", 10_000_000) not in log  # would have had to run before it
    assert ("low", 20_000_000) in log
    assert [n for n, t in log if t == 20_000_000] == ["low", "adder", "same"]


def test_add_task_validation() -> None:
    sched = Scheduler(SimClock())
    sched.add_task("a", 10, lambda t: None)
    with pytest.raises(ValueError, match="already"):
        sched.add_task("a", 10, lambda t: None)
    with pytest.raises(ValueError, match="rate_hz"):
        sched.add_task("b", 0, lambda t: None)
    with pytest.raises(ValueError, match="phase_ns"):
        sched.add_task("c", 10, lambda t: None, phase_ns=-1)
    with pytest.raises(ValueError, match="power of two"):
        Scheduler(SimClock(), stats_window=1000)


def test_late_simulated_task_counts_overruns_and_skips() -> None:
    clock = SimClock()
    sched = Scheduler(clock)
    calls: list[int] = []

    def hog(t: int) -> None:  # a task that "takes" 25 ms of a 10 ms period once
        calls.append(t)
        if len(calls) == 2:
            clock.sleep_until(t + 25_000_000)

    sched.add_task("hog", 100, hog)
    sched.run(100_000_000)
    s = sched.stats()["hog"]
    # the call at 10 ms ends at 35 ms: deadline 20 runs late at 35 (after its next
    # deadline, 30: one overrun), 30 is skipped (missed), 40 is back on the grid
    assert calls == [0, 10_000_000, 35_000_000, 40_000_000, 50_000_000, 60_000_000,
                     70_000_000, 80_000_000, 90_000_000]
    assert (s.overruns, s.missed, s.jitter_max_ns) == (1, 1, 15_000_000)
    assert s.period_max_ns == 25_000_000


def test_latency_recording() -> None:
    sched = Scheduler(SimClock())
    for ns in [100, 200, 300, 400, 10_000]:
        sched.record_latency("sample_to_cmd", ns)
    lat = sched.latency_stats()["sample_to_cmd"]
    assert lat.count == 5 and lat.max_ns == 10_000 and lat.p50_ns == 300.0


def test_stats_window_ring_keeps_latest() -> None:
    sched = Scheduler(SimClock(), stats_window=16)
    sched.add_task("t", 100, lambda t: None)
    sched.run(NS_PER_S)
    s = sched.stats()["t"]
    assert s.calls == 100 and s.window == 16 and s.period_p99_ns == 10_000_000


def test_empty_stats_are_nan() -> None:
    sched = Scheduler(SimClock())
    sched.add_task("t", 10, lambda t: None, phase_ns=5 * NS_PER_S)
    sched.run(NS_PER_S)
    s = sched.stats()["t"]
    assert s.calls == 0 and math.isnan(s.jitter_p50_ns)


def test_wall_clock_run_reports_plausible_jitter() -> None:
    sched = Scheduler(WallClock(spin_ns=200_000))
    sched.add_task("intent", 150, lambda t: None, order=20)
    sched.add_task("motion", 500, lambda t: None, order=30)
    # SCHED_FIFO where permitted, as the program runs (--rt-priority): the machine then
    # gives the loop the CPU it asks for however loaded it is (scripts/stress-wallclock)
    with realtime_here(RT_PRIORITY):
        sched.run(2 * NS_PER_S)
    end_ns = sched.clock.now_ns()
    stats = sched.stats()
    m, i = stats["motion"], stats["intent"]
    # a call that starts late counts the deadlines it passed as missed, up to its start,
    # which for the last one can be after the 2 s: at most the deadlines up to the end
    assert 990 <= m.calls + m.missed <= end_ns * 500 // NS_PER_S + 1 and m.calls > 900
    assert 295 <= i.calls + i.missed <= end_ns * 150 // NS_PER_S + 1
    for s in (m, i):
        assert 0 <= s.jitter_p50_ns <= s.jitter_p99_ns <= s.jitter_max_ns
        assert s.jitter_p50_ns < 5_000_000  # loose: recorded and sane, not a timing test
        assert s.period_p50_ns == pytest.approx(NS_PER_S / s.rate_hz, rel=0.2)


rates = st.lists(st.integers(1, 2000), min_size=1, max_size=5)


@given(rates=rates, phases=st.lists(st.integers(0, 50_000_000), min_size=5, max_size=5),
       until=st.integers(0, 3 * NS_PER_S))
def test_calls_match_floor_formula(rates: list[int], phases: list[int], until: int) -> None:
    sched = Scheduler(SimClock())
    last: dict[str, int] = {}
    for j, r in enumerate(rates):
        sched.add_task(f"t{j}", r, lambda t, j=j: last.__setitem__(f"t{j}", t),
                       phase_ns=phases[j], order=j % 2)
    sched.run(until)
    stats = sched.stats()
    for j, r in enumerate(rates):
        n = expected_calls(r, phases[j], until)
        assert stats[f"t{j}"].calls == n
        if n:
            assert last[f"t{j}"] == phases[j] + ((n - 1) * NS_PER_S) // r
