"""Safety invariants of the sample-driven intent step (firmware_bridge/intent_trigger.py),
swept by hypothesis over sample streams of every shape: a steady stream at the vehicle's
rate, floods up to 10 kHz, gaps longer than the stale bound, a stream that starts late
or stops, in any mix. The real controller, link and simulated drives on a simulated
clock (``hil.dut.rig.Rig``), each motion tick looked at.

Invariants (the limits restated here, independently of the vehicle file and module):

1. **Never a stale sample.** At every motion tick in READY or DRIVING with the fault
   latch clear, the sample the controller holds is at most ``STALE_NS`` old; in the
   other states after BOOT too, or the tick is within one sample period of leaving
   BOOT (the stale check is held during BOOT); before the first sample, the tick is
   within the first-sample wait.
2. **Never more often than the ADC delivers.** Each step on a sample uses one newer
   than the step before (so no more steps than samples) and the newest the source has
   at that instant; two such steps are at least ``1 / MAX_RATE_HZ`` apart.
3. **A step without a new sample only when the stream is stale or missing**, and then
   at most once every ``1 / INTENT_HZ``.
"""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.adc import AdcSample
from firmware_bridge.clock import SimClock
from firmware_bridge.config import load_vehicle_and_profile
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig
from hil.riders.contact import RiderModel, load_rider
from hil.scenario.replay_adc import ReplayAdc
from tests.support.hypothesis_profiles import costly

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")
NS = 1_000_000_000
MS = 1_000_000
STALE_NS = 20 * MS               # qolo safety.stale_sample_s 0.02
FIRST_SAMPLE_NS = 1 * NS         # qolo safety.first_sample_timeout_s 1.0
MAX_RATE_HZ = 200                # qolo intent.max_rate_hz
INTENT_HZ = 150                  # qolo intent.rate_hz (the ADC's sample rate)
RUN_NS = 1_500 * MS

#: a stretch of the stream: (count, gap between samples in µs)
_stretch = st.one_of(
    st.tuples(st.integers(1, 60), st.integers(100, 1_000)),        # a flood: 1-10 kHz
    st.tuples(st.integers(1, 60), st.integers(6_000, 7_400)),      # about the ADC's rate
    st.tuples(st.integers(1, 3), st.integers(19_000, 60_000)),     # gaps past stale
)


@st.composite
def streams(draw: st.DrawFn) -> np.ndarray:
    """Strictly increasing sample times (ns) within the run, from stretches."""
    t = draw(st.integers(0, 1_200 * MS))  # the first sample: up to past the first wait
    out: list[int] = []
    for n, gap_us in draw(st.lists(_stretch, min_size=1, max_size=12)):
        for _ in range(n):
            if t >= RUN_NS:
                break
            out.append(t)
            t += gap_us * 1_000 + draw(st.integers(0, 999))
    return np.asarray(out, dtype=np.int64)


Steps = list[tuple[int, AdcSample | None]]
Ticks = list[tuple[int, int, bool, int | None]]


def _run(t: np.ndarray) -> tuple[Steps, Ticks, int | None]:
    """The intent steps (time, sample), each motion tick (time, state, latched, held
    sample time) and when BOOT was left (ns; None: never) of a neutral rider's samples
    at ``t``."""
    z = np.zeros(t.size)
    rider = RiderModel(VEHICLE, load_rider("nominal"), np.random.default_rng(int(t.size)))
    values = np.asarray(rider.channels(z, z, z, z), dtype=float)
    sched = Scheduler(SimClock())
    rig = Rig(VEHICLE, PROFILE, ReplayAdc(VEHICLE.channels, t, values), sched)
    c = rig.controller
    steps: Steps = []
    ticks: Ticks = []
    step = c.intent_step

    def counted(sample: AdcSample | None, t_ns: int) -> None:
        steps.append((t_ns, sample))
        step(sample, t_ns)

    def record(now: int) -> None:
        ticks.append((now, int(c.state), c.latch.latched,
                      None if c.sample is None else c.sample.t_ns))

    c.intent_step = counted  # type: ignore[method-assign]
    rig.add_tasks()
    sched.add_task("test_record", 500, record, order=45)
    try:
        sched.run(RUN_NS)
    finally:
        rig.shutdown(sched.clock.now_ns())
    boot_left = next((tr.t_ns for tr in c.transitions
                      if tr.src == S.BOOT and tr.dst != S.BOOT), None)
    return steps, ticks, boot_left


@given(streams())
@costly()
def test_no_stale_sample_is_used_and_a_flood_never_runs_intent_more_often_than_the_adc(
        t: np.ndarray) -> None:
    steps, ticks, boot_left_ns = _run(t)
    _never_a_stale_sample(ticks, boot_left_ns)
    if t.size and t[0] < 200 * MS:  # a stream that starts early: judged after BOOT
        assert boot_left_ns is not None
    _never_more_often_than_the_adc(t, steps)


def _never_a_stale_sample(ticks: Ticks,
                          boot_left_ns: int | None) -> None:
    """Invariant 1; in a state where the rider cannot move the vehicle (WAIT_NEUTRAL,
    stopping) the stale check, held during BOOT, looks again within one sample period
    of leaving it."""
    for now, state, latched, held in ticks:
        if state == int(S.BOOT) or latched:
            continue
        assert boot_left_ns is not None
        if held is None:
            assert now <= FIRST_SAMPLE_NS, (now, state)
        elif state in (int(S.READY), int(S.DRIVING)):
            assert now - held <= STALE_NS, (now, held, state)
        else:
            assert now - held <= STALE_NS or now - boot_left_ns <= NS // INTENT_HZ, (
                now, held, state, boot_left_ns)


def _never_more_often_than_the_adc(t: np.ndarray, steps: Steps) -> None:
    """Invariants 2 and 3."""
    times = {int(x) for x in t}
    used = -1
    on_sample: list[int] = []
    without: list[tuple[int, int]] = []  # (step time, the newest sample used so far)
    for now, sample in steps:
        i = int(np.searchsorted(t, now, side="right")) - 1
        if sample is not None and sample.t_ns > used:
            assert sample.t_ns in times and sample.t_ns <= now
            assert i >= 0 and sample.t_ns == int(t[i])    # the newest the source has then
            used = sample.t_ns
            on_sample.append(now)
        else:
            without.append((now, used))
    assert len(on_sample) <= t.size
    assert np.all(np.diff(on_sample) >= NS // MAX_RATE_HZ), np.diff(on_sample).min()
    for now, last in without:  # only once stale (or, before any sample, missing)
        assert now > (FIRST_SAMPLE_NS if last < 0 else last + STALE_NS), (now, last)
    w = [now for now, _ in without]
    for a, b in itertools.pairwise(w):
        assert b - a >= NS // INTENT_HZ or any(a < s < b for s in on_sample), (a, b)
