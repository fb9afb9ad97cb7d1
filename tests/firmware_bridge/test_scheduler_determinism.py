"""Determinism and timing of the whole controller on the scheduler (issue 3, "must show").

``tests/firmware_bridge/test_scheduler.py`` covers the scheduler alone (a simulated hour, exact
counts, bit-identical call logs, wall-clock jitter of empty tasks). Here the
whole rig runs: controller, ``OdriveCanSimple``, two simulated drives on
``virtual``, plant and recorder.

* simulated time: the same inputs (rider, faults, rng seed for the drives'
  frame loss) give bit-identical signal tables and event lists across runs; a
  different seed gives a different table (the check is not vacuous);
* wall clock: a ~2 s run reports per-task period and jitter figures; only
  recorded and plausible (no tight timing bounds on a loaded CI machine).
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_bridge.clock import SimClock, WallClock
from firmware_bridge.config import load_vehicle_and_profile
from firmware_bridge.intent_trigger import add_intent_task
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig, TimedAction
from hil.record.signals import Signals
from hil.riders.contact import RiderModel, load_rider
from hil.scenario.replay_adc import ReplayAdc, sample_times_ns
from tests.support.processes import realtime_here

#: SCHED_FIFO priority of the wall-clock run (as the program's --rt-priority in tests)
RT_PRIORITY = 20

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")
NS = 1_000_000_000


def _adc(duration_s: float) -> ReplayAdc:
    t = sample_times_ns(VEHICLE.intent.rate_hz, round(duration_s * NS) + NS)  # the ADC rate
    ts = t / NS
    pr = np.where((ts > 1.3) & (ts < 2.6), 0.7, 0.0)
    cop = np.where(ts > 2.0, 0.5, 0.0)
    thumbs = np.where((ts > 3.8) & (ts < 4.3), 1.0, 0.0)
    rider = RiderModel(VEHICLE, load_rider("p2"), np.random.default_rng(3), p_max=PROFILE.p_max)
    values = rider.channels(cop, pr, thumbs, thumbs)
    values[(ts > 4.4) & (ts < 4.45), 2] = np.nan  # a sensor fault
    return ReplayAdc(VEHICLE.channels, t, values)


def _run(seed: int, duration_s: float = 4.8) -> Signals:
    sched = Scheduler(SimClock())
    rig = Rig(VEHICLE, PROFILE, _adc(duration_s), sched, rng=np.random.default_rng(seed))
    assert rig.sims is not None
    sims = rig.sims
    rig.add_actions([
        TimedAction(round(1.5 * NS), "drop 5 %", lambda: sims.set_fault("drop", "both", p=0.05)),
        TimedAction(round(2.5 * NS), "drop off", lambda: sims.clear_fault("drop", "both")),
    ])
    rig.add_tasks()
    end = round(duration_s * NS)
    sched.run(end)
    rig.shutdown(end)
    return rig.recorder.finish()


def test_whole_controller_is_bit_identical_across_runs() -> None:
    a, b, c = _run(3), _run(3), _run(4)
    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        assert a.columns[name].tobytes() == b.columns[name].tobytes(), name
    assert a.events == b.events
    states = {int(s) for s in a.columns["state"]}
    assert {int(S.DRIVING), int(S.FAULT)} <= states  # the run drove, reversed and faulted
    assert a.columns["v_cmd_mps"].min() < 0.0 < a.columns["v_cmd_mps"].max()
    assert any(a.columns[n].tobytes() != c.columns[n].tobytes() for n in a.columns)


def test_simulators_inside_the_motion_task_equal_a_task_of_their_own() -> None:
    """Rig.add_tasks runs the simulated drives at the start of each motion task; the
    same run with the simulators as their own earlier task gives the same bytes."""
    fused = _run(5)
    sched = Scheduler(SimClock())
    rig = Rig(VEHICLE, PROFILE, _adc(4.8), sched, rng=np.random.default_rng(5))
    assert rig.sims is not None
    sims = rig.sims
    rig.add_actions([
        TimedAction(round(1.5 * NS), "drop 5 %", lambda: sims.set_fault("drop", "both", p=0.05)),
        TimedAction(round(2.5 * NS), "drop off", lambda: sims.clear_fault("drop", "both")),
    ])
    sched.add_task("faults", VEHICLE.motion.rate_hz, rig._fault_task, order=5)
    sims.add_to(sched, order=10)
    add_intent_task(sched, rig.controller, order=20)  # as Rig.add_tasks does
    sched.add_task("motion", VEHICLE.motion.rate_hz, rig.motion_task, order=30)
    end = round(4.8 * NS)
    sched.run(end)
    rig.shutdown(end)
    split = rig.recorder.finish()
    for name in fused.columns:
        assert fused.columns[name].tobytes() == split.columns[name].tobytes(), name
    assert fused.events == split.events


def test_wall_clock_run_of_the_full_rig_reports_plausible_jitter() -> None:
    sched = Scheduler(WallClock(VEHICLE.motion.wall_spin_ns))
    rig = Rig(VEHICLE, PROFILE, _adc(2.0), sched)
    rig.add_tasks()
    with realtime_here(RT_PRIORITY):   # SCHED_FIFO where permitted, as the program runs
        sched.run(2 * NS)
    end_ns = sched.clock.now_ns()
    rig.shutdown(end_ns)
    stats = sched.stats()
    assert set(stats) == {"intent", "motion"}  # the simulators tick inside the motion task
    for name, st in stats.items():
        expected = 2 * st.rate_hz
        # a call that starts late counts the deadlines it passed as missed, up to its start,
        # which for the last one can be after the 2 s: at most the deadlines up to the end
        passed = end_ns * st.rate_hz // NS + 1
        if name == "motion":
            assert expected - 2 <= st.calls + st.missed <= passed, (name, st, end_ns)
        else:  # the intent step runs on each sample (150 Hz): a late one takes the newest
            assert st.missed == 0 and st.calls <= passed, (name, st, end_ns)
        assert st.calls > 0.5 * expected  # most deadlines ran even on a loaded machine
        assert 0 <= st.jitter_p50_ns <= st.jitter_p99_ns <= st.jitter_max_ns
        assert st.jitter_p50_ns < 5_000_000  # loose: recorded and sane, not a timing test
        assert 0.5 * NS / st.rate_hz <= st.period_p50_ns <= 1.5 * NS / st.rate_hz
        assert st.period_max_ns >= st.period_p99_ns >= st.period_p50_ns
    m = stats["motion"]
    print(f"\nwall-clock rig, motion: jitter p50 {m.jitter_p50_ns / 1e3:.0f} us, "
          f"p99 {m.jitter_p99_ns / 1e3:.0f} us, max {m.jitter_max_ns / 1e3:.0f} us, "
          f"overruns {m.overruns}, missed {m.missed}")
    states = [tr.dst for tr in rig.controller.transitions]
    assert states[:2] == [S.BOOT, S.WAIT_NEUTRAL]  # the drives came up in real time
