"""TickClock (hil/checks/base.py): the periods a wall-clock run's motion loop lost,
against a model of the scheduler's rule (a tick that starts after the next deadline
makes it skip every deadline already passed), fed in any chunks."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.checks.base import TickClock

PERIOD_NS = 2_000_000


def scheduled_rows(lateness_ns: list[int], first_k: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row times (s) of a loop whose n-th run starts ``lateness_ns[n]`` after its deadline,
    the deadlines following the scheduler's skip rule; the periods lost before each row,
    and those lost once it ran (its own lateness included)."""
    k, t, lost, after, skipped = first_k, [], [], [], 0
    for late in lateness_ns:
        start = k * PERIOD_NS + late
        t.append(start / 1e9)
        lost.append(skipped)
        nxt = k + 1
        if start > nxt * PERIOD_NS:          # the scheduler's _skip: deadlines passed are gone
            nxt = start // PERIOD_NS + 1
            skipped += nxt - (k + 1)
        after.append(skipped)
        k = nxt
    return np.asarray(t), np.asarray(lost), np.asarray(after)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.integers(0, PERIOD_NS - 1), st.integers(0, 3 * PERIOD_NS)),
                min_size=1, max_size=80),
       st.integers(0, 50), st.lists(st.integers(0, 80), max_size=5))
def test_lost_periods_follow_the_schedulers_skips_in_any_chunks(
        lateness: list[int], first_k: int, cuts: list[int]) -> None:
    # what times alone cannot tell: a first row more than a period late (it looks like
    # the next deadline's, on time), and a start exactly on the next deadline (to the ns)
    lateness = [lateness[0] % PERIOD_NS] + [x + (x > 0 and x % PERIOD_NS == 0)
                                            for x in lateness[1:]]
    t, lost, after = scheduled_rows(lateness, first_k)
    clock = TickClock(PERIOD_NS)
    bounds = sorted({0, t.size, *[min(c, t.size) for c in cuts]})
    ran = np.concatenate([clock.ticks_run_time(t[a:b]) for a, b in itertools.pairwise(bounds)])
    # the lost periods are found at the row after the skip, or at the late row itself
    # (its start already past the next deadline): never more, never later
    found = np.round((t - ran) * 1e9 / PERIOD_NS).astype(int)
    assert np.all(found >= lost), (found, lost)
    assert np.all(found <= after), (found, lost, after)
    assert clock.lost_ticks == int(found[-1])


@given(st.lists(st.integers(0, PERIOD_NS - 1), min_size=1, max_size=60), st.integers(0, 50))
def test_no_lost_tick_leaves_the_times_as_they_are(lateness: list[int], first_k: int) -> None:
    t, lost, _ = scheduled_rows(lateness, first_k)
    assert not lost.any()
    clock = TickClock(PERIOD_NS)
    assert np.array_equal(clock.ticks_run_time(t), t) and clock.lost_ticks == 0


def test_simulated_time_rows_lose_nothing() -> None:
    t = np.arange(1, 5001) * (PERIOD_NS / 1e9)
    clock = TickClock(PERIOD_NS)
    assert np.array_equal(clock.ticks_run_time(t), t) and clock.lost_ticks == 0
