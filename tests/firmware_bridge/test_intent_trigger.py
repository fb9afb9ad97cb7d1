"""The sample-driven intent step (firmware_bridge/intent_trigger.py) in simulated time,
on the real controller, link and simulated drives (``hil.dut.rig.Rig``): it runs at
each sample's time, a sample's command comes at the next motion tick, a flood is
rate-limited by its sample times, a stream that stops is stale the instant its last
sample is, the first sample is waited for up to ``safety.first_sample_timeout_s``,
and ``intent.trigger: fixed_rate`` keeps the former 150 Hz ticks.

The rules restated here, independently of the module (times in ns):
a sample is stepped on when at least 1/max_rate_hz passed since the last step's
sample time (a flood: at exactly that rate); SENSOR_STALE at last sample + stale_sample_s + 1 ns; SENSOR_NO_SAMPLE at
power-up + first_sample_timeout_s + 1 ns (once the drives are up).
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_bridge.adc import AdcSample, AdcSource
from firmware_bridge.clock import SimClock
from firmware_bridge.config import VehicleConfig, load_vehicle_and_profile
from firmware_bridge.faults import FaultKind
from firmware_bridge.intent_trigger import IntentTrigger, intent_mode
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig
from hil.riders.contact import RiderModel, load_rider
from hil.scenario.replay_adc import ReplayAdc, sample_times_ns

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")
NS = 1_000_000_000
MS = 1_000_000
MOTION_NS = 2 * MS               # qolo motion.rate_hz 500, restated
STALE_NS = 20 * MS               # qolo safety.stale_sample_s 0.02
FIRST_SAMPLE_NS = 1 * NS         # qolo safety.first_sample_timeout_s 1.0
MAX_RATE_HZ = 200                # qolo intent.max_rate_hz
LEAN_AT_NS = 1_700 * MS + 3_211  # off every tick grid


def _values(t: np.ndarray, lean_from_ns: int | None) -> np.ndarray:
    pressure = np.zeros(t.size) if lean_from_ns is None else np.where(t >= lean_from_ns, 1.0, 0.0)
    z = np.zeros(t.size)
    rider = RiderModel(VEHICLE, load_rider("nominal"), np.random.default_rng(0))
    return np.asarray(rider.channels(z, pressure, z, z), dtype=float)


class _Run:
    """A rig on a simulated clock over the given sample times; each motion tick kept."""

    def __init__(self, t: np.ndarray, *, lean_from_ns: int | None = LEAN_AT_NS,
                 vehicle: VehicleConfig = VEHICLE, adc: AdcSource | None = None) -> None:
        self.t = t
        self.sched = Scheduler(SimClock())
        src = adc or ReplayAdc(vehicle.channels, t, _values(t, lean_from_ns))
        self.rig = Rig(vehicle, PROFILE, src, self.sched)
        self.c = self.rig.controller
        self.steps: list[int] = []
        step = self.c.intent_step

        def counted(sample: AdcSample | None, t_ns: int) -> None:
            self.steps.append(t_ns)
            step(sample, t_ns)
        self.c.intent_step = counted  # type: ignore[method-assign]
        self.rows: list[tuple[int, float]] = []
        self.rig.add_tasks()
        self.sched.add_task("test_record", 500, self._record, order=45)

    def _record(self, now: int) -> None:
        self.rows.append((now, self.c.cmd.v_mps))

    def run(self, t_ns: int) -> _Run:
        self.sched.run(t_ns)
        return self

    def first_moving_ns(self) -> int:
        return next(t for t, v in self.rows if v != 0.0)

    def fault(self) -> tuple[FaultKind, int] | None:
        tr = next((x for x in self.c.transitions if x.dst == S.FAULT), None)
        return None if tr is None or tr.fault is None else (tr.fault.kind, tr.t_ns)

    def close(self) -> None:
        self.rig.shutdown(self.sched.clock.now_ns())


def test_the_step_runs_at_each_sample_and_its_command_comes_at_the_next_motion_tick() -> None:
    t = sample_times_ns(150, 3 * NS, phase_ns=1_234_567)  # off the motion grid
    r = _Run(t).run(3 * NS)
    assert intent_mode(r.c) == "sample" and isinstance(r.rig.intent_trigger, IntentTrigger)
    assert r.steps == [int(x) for x in t]                 # every sample, at its own time
    lean = int(t[np.searchsorted(t, LEAN_AT_NS)])          # the first leaning sample
    first = r.first_moving_ns()
    assert lean <= first < lean + MOTION_NS                # the next motion tick
    assert first == -(-lean // MOTION_NS) * MOTION_NS
    assert r.c.state == S.DRIVING and r.fault() is None
    r.close()


def test_a_flood_is_rate_limited_by_sample_times_not_faulted() -> None:
    t = sample_times_ns(2000, 3 * NS)            # 2 kHz: ten times the most allowed
    r = _Run(t).run(3 * NS)
    steps = np.array(r.steps)
    gap_ns = NS // MAX_RATE_HZ
    assert steps.size <= 3 * MAX_RATE_HZ + 1 and np.all(np.diff(steps) >= gap_ns)
    assert np.all(np.diff(steps) == gap_ns)      # a steady flood: exactly at the rate
    assert r.c.state == S.DRIVING and r.fault() is None
    assert r.rig.intent_trigger is not None and r.rig.intent_trigger.limited > 0
    # the lean waits at most one gap for its step, then one motion period
    assert r.first_moving_ns() - LEAN_AT_NS <= gap_ns + MOTION_NS
    r.close()


def test_a_stream_that_stops_is_stale_the_instant_its_last_sample_is() -> None:
    t = sample_times_ns(150, 2 * NS)
    r = _Run(t, lean_from_ns=None).run(3 * NS)
    last = int(t[-1])
    assert r.fault() == (FaultKind.SENSOR_STALE, last + STALE_NS + 1)
    # nothing ran between the last sample and that instant
    assert [x for x in r.steps if last < x < last + STALE_NS + 1] == []
    r.close()


def test_a_frozen_stretch_is_stale_at_the_same_instant_as_a_stop() -> None:
    t = sample_times_ns(150, 3 * NS)
    frozen = (t >= 2 * NS) & (t < 2 * NS + 200 * MS)
    adc = ReplayAdc(VEHICLE.channels, t, _values(t, None), frozen)
    r = _Run(t, adc=adc).run(3 * NS)
    last = int(t[~frozen & (t < 2 * NS)][-1])
    assert r.fault() == (FaultKind.SENSOR_STALE, last + STALE_NS + 1)
    r.close()


@pytest.mark.parametrize("first_ns", [500 * MS, FIRST_SAMPLE_NS])
def test_samples_that_start_within_the_first_sample_wait_are_not_a_fault(first_ns: int) -> None:
    t = sample_times_ns(150, 4 * NS, phase_ns=first_ns)
    r = _Run(t, lean_from_ns=None).run(4 * NS)
    assert r.fault() is None and r.c.state == S.READY
    assert not r.c.waiting_for_sample
    r.close()


def test_no_sample_by_the_end_of_the_wait_is_the_stream_missing() -> None:
    t = sample_times_ns(150, 4 * NS, phase_ns=FIRST_SAMPLE_NS + 2)
    r = _Run(t, lean_from_ns=None).run(4 * NS)
    assert r.fault() == (FaultKind.SENSOR_NO_SAMPLE, FIRST_SAMPLE_NS + 1)
    r.close()


def test_no_sample_while_the_drives_come_up_faults_as_soon_as_they_are() -> None:
    v = VEHICLE.model_copy(update={"safety": VEHICLE.safety.model_copy(
        update={"first_sample_timeout_s": 0.01})})
    r = _Run(sample_times_ns(150, 4 * NS, phase_ns=2 * NS), vehicle=v, lean_from_ns=None)
    r.run(2 * NS)
    up = next(x.t_ns for x in r.c.transitions if x.dst == S.WAIT_NEUTRAL)
    assert up > 10 * MS                       # the wait ended during BOOT
    kind, at = r.fault() or (None, 0)
    assert kind is FaultKind.SENSOR_NO_SAMPLE
    assert up <= at <= up + NS // 150         # looked at again every sample period
    r.close()


def test_fixed_rate_keeps_the_intent_ticks_whenever_the_samples_come() -> None:
    v = VEHICLE.model_copy(update={"intent": VEHICLE.intent.model_copy(
        update={"trigger": "fixed_rate"})})
    t = sample_times_ns(1000, 3 * NS)
    r = _Run(t, vehicle=v).run(3 * NS)
    assert intent_mode(r.c) == "fixed_rate" and r.rig.intent_trigger is None
    assert r.sched.stats()["intent"].calls == 450     # 150 Hz for 3 s
    # the lean waits for the next intent tick, then the next motion tick
    lean = int(t[np.searchsorted(t, LEAN_AT_NS)])
    tick = -(-lean * 150 // NS) * NS // 150
    assert r.first_moving_ns() == -(-tick // MOTION_NS) * MOTION_NS
    r.close()


class _Blind(AdcSource):
    """A source that can say neither when its samples come nor that one arrived."""

    def __init__(self, inner: ReplayAdc) -> None:
        self.channels, self._inner = inner.channels, inner

    def read(self, now_ns: int) -> AdcSample | None:
        return self._inner.read(now_ns)


def test_a_source_that_cannot_say_when_samples_come_is_read_at_fixed_ticks() -> None:
    t = sample_times_ns(1000, 2 * NS)
    r = _Run(t, adc=_Blind(ReplayAdc(VEHICLE.channels, t, _values(t, None))))
    r.run(2 * NS)
    assert intent_mode(r.c) == "fixed_rate" and r.sched.stats()["intent"].calls == 300
    r.close()


def test_two_runs_are_the_same_to_the_nanosecond() -> None:
    t = sample_times_ns(1000, 3 * NS, phase_ns=777)
    a, b = _Run(t).run(3 * NS), _Run(t).run(3 * NS)
    assert a.steps == b.steps and a.rows == b.rows
    a.close()
    b.close()
