"""A stateful hypothesis test of the whole controller (issue 15, step 9).

A :class:`~hypothesis.stateful.RuleBasedStateMachine` drives the real
controller, the real ODrive protocol and two simulated drives on a ``virtual``
bus (``hil.dut.rig.Rig``) *incrementally*: each rule changes the rider's posture,
the thumbs, injects or clears a fault (sensor NaN / out of range / saturated /
stale, drive silent / error / no feedback, CAN send failure, emergency stop),
asks for a fault reset, or lets simulated time run. Rules may depend on the
state reached (a thumb press at standstill, a reset only while latched), so
sequences reach states a one-shot timeline rarely does.

Invariants:

- after every step, on every motion tick recorded so far: the speed and
  wheel limits, the acceleration limits (emergency values only in FAULT/ESTOP),
  no negative ``v_ref`` while the gate is closed, a latch only in FAULT/ESTOP;
- at the end of each sequence, every invariant of docs/design.md, the safety chain as
  ``tests/firmware_bridge/test_controller_properties.py`` states them from its second
  specification (``check_all``: limits, backward gate, hold-to-run, fault stop
  and drives IDLE, fault detection bounds, start interlock, latch and resets,
  transitions with causes), on the trace of the whole sequence.

Examples: the ``ci`` hypothesis profile runs 100 sequences (a costly property:
``tests/support/hypothesis_profiles.py``), ``nightly`` 10,000
(``HYPOTHESIS_PROFILE=nightly scripts/test tests/firmware_bridge/test_controller_stateful.py``).
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from firmware_bridge.adc import AdcSample, AdcSource
from firmware_bridge.clock import SimClock
from firmware_bridge.intent_trigger import add_intent_task
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig
from tests.support.controller_spec import (
    A_EMERGENCY_MPS2,
    A_MAX_MPS2,
    ADC_HZ,
    ALPHA_EMERGENCY_RADPS2,
    ALPHA_MAX_RADPS2,
    CH,
    DRIVE_FAULTS,
    DT,
    EPS,
    FAULT_KINDS,
    MAX_PRESSURE_FRACTION,
    MOTION_HZ,
    NS,
    OMEGA_MAX_RADPS,
    PROFILE,
    RIDER,
    SENSOR_VALUE_FAULTS,
    V_BACK_MAX_MPS,
    V_MAX_MPS,
    VEHICLE,
    WHEEL_MAX_RADPS,
    Case,
    Fault,
    Trace,
    check_all,
    intent_times,
)
from tests.support.hypothesis_profiles import costly

MS = 1_000_000
#: simulated ms the teardown runs on (x2, see advance) before judging the sequence
TEARDOWN_MS = 60
STOPPING = (int(S.FAULT), int(S.ESTOP))
ROW_NAMES = ("t", "state", "vref", "wref", "v", "w", "wl", "wr", "gate", "latched",
             "simvl", "simvr", "siml", "simr")


class LiveAdc(AdcSource):
    """Samples at ADC_HZ of the rider's current posture (the nominal rider's contact
    model), made block by block as time advances and kept for the final check;
    ``frozen`` samples are not taken (a stale sensor). It knows when its samples come
    (every 1/ADC_HZ): the intent step runs at each one taken."""

    knows_sample_times = True

    def __init__(self) -> None:
        self.channels = tuple(CH)
        self.t: list[int] = []
        self.rows: list[np.ndarray] = []
        self.frozen: list[bool] = []
        self.src: list[int] = []  # per sample: the sample actually returned (-1: none)

    def extend(self, until_ns: int, pressure: float, cop: float, tl: float, tr: float,
               override: tuple[int, float] | None, frozen: bool) -> None:
        """Samples up to (and including the first at or after) ``until_ns``."""
        k0 = len(self.t)
        k1 = until_ns * ADC_HZ // NS + 2
        if k1 <= k0:
            return
        k = np.arange(k0, k1, dtype=np.int64)
        n = k.size
        vals = RIDER.channels(np.full(n, cop), np.full(n, pressure), np.full(n, tl),
                              np.full(n, tr))
        vals = np.asarray(vals, dtype=float)
        if override is not None:
            vals[:, override[0]] = override[1]
        for i in range(n):
            self.t.append(int(k[i]) * NS // ADC_HZ)
            self.rows.append(vals[i])
            self.frozen.append(frozen)
            prev = self.src[-1] if self.src else -1
            self.src.append(prev if frozen else len(self.src))

    def next_sample_ns(self, after_ns: int) -> int:
        """The next sample time of the ADC_HZ grid after ``after_ns`` (made later, when
        time gets there; if it is then frozen, the step finds nothing new)."""
        i = bisect.bisect_right(self.t, after_ns)
        while i < len(self.t) and self.src[i] != i:  # made and frozen: not taken
            i += 1
        if i < len(self.t):
            return self.t[i]
        k = max(len(self.t), -(-(after_ns + 1) * ADC_HZ // NS))
        return k * NS // ADC_HZ

    def read(self, now_ns: int) -> AdcSample | None:
        i = bisect.bisect_right(self.t, now_ns) - 1
        if i < 0 or self.src[i] < 0:
            return None
        j = self.src[i]
        return AdcSample(self.t[j], tuple(self.rows[j].tolist()))


class ControllerMachine(RuleBasedStateMachine):
    """The controller under sequences of rider actions, faults and resets."""

    def __init__(self) -> None:
        super().__init__()
        self.adc = LiveAdc()
        self.sched = Scheduler(SimClock())
        self.rig = Rig(VEHICLE, PROFILE, self.adc, self.sched)
        self.c, self.sims = self.rig.controller, self.rig.sims
        assert self.sims is not None
        self.now_ns = 0
        self.pressure = self.cop = self.tl = self.tr = 0.0
        self.override: tuple[int, float] | None = None
        self.frozen = False
        self.fault: Fault | None = None
        self.fault_active = False
        self.reset_pending = False
        self.requests: list[tuple[int, bool, bool, float, float]] = []
        self.rows: list[tuple[float, ...]] = []
        self.checked = 0
        self.sims.add_to(self.sched, order=10)
        add_intent_task(self.sched, self.c, order=20)
        self.sched.add_task("reset", 100, self._reset_task, order=25)
        self.sched.add_task("motion", MOTION_HZ, self.c.motion_task, order=30)
        self.sched.add_task("record", MOTION_HZ, self._record, order=40)

    # -- tasks ---------------------------------------------------------------------------
    def _reset_task(self, now: int) -> None:
        if self.reset_pending:
            self.reset_pending = False
            c = self.c
            latched, v, w = c.latch.latched, c.cmd.v_mps, c.cmd.omega_radps
            self.requests.append((now, c.request_reset(now), latched, v, w))

    def _record(self, now: int) -> None:
        c, left, right = self.c, self.sims.left, self.sims.right  # type: ignore[union-attr]
        cmd = c.cmd
        self.rows.append((now, int(c.state), c.v_ref_mps, c.omega_ref_radps, cmd.v_mps,
                          cmd.omega_radps, cmd.left_radps, cmd.right_radps, float(c.gate_open),
                          float(c.latch.latched), left.vel_turns_s, right.vel_turns_s,
                          left.axis_state, right.axis_state))

    # -- rules ---------------------------------------------------------------------------
    @initialize(lean=st.one_of(st.none(), st.floats(0.3, MAX_PRESSURE_FRACTION)),
                cop=st.floats(-1.0, 1.0))
    def power_up(self, lean: float | None, cop: float) -> None:
        """Power-up relaxed (through the start interlock into READY), or leaning on the
        bar (the interlock must hold the vehicle until the rider relaxes)."""
        if lean is None:
            self.advance(600)
        else:
            self.lean(lean, cop)
            self.advance(300)

    @rule(ms=st.integers(1, 250))
    def advance(self, ms: int) -> None:
        """Let 2·ms of simulated time run with the current stimulus."""
        end = self.now_ns + 2 * ms * MS
        self.adc.extend(end, self.pressure, self.cop, self.tl, self.tr, self.override,
                        self.frozen)
        self.sched.run(end)
        self.now_ns = end

    @rule(pressure=st.one_of(st.just(0.0), st.floats(0.0, 0.3),
                             st.floats(0.2, MAX_PRESSURE_FRACTION)),
          cop=st.floats(-1.0, 1.0))
    def lean(self, pressure: float, cop: float) -> None:
        self.pressure, self.cop = pressure, cop

    @rule()
    def release(self) -> None:
        self.pressure = self.tl = self.tr = 0.0

    @rule(left=st.one_of(st.just(0.0), st.floats(0.25, 1.0)),
          right=st.one_of(st.just(0.0), st.floats(0.25, 1.0)))
    def thumbs(self, left: float, right: float) -> None:
        self.tl, self.tr = left, right

    @precondition(lambda self: self.c.state in (S.READY, S.DRIVING)
                  and abs(self.c.cmd.v_mps) < 0.05 and abs(self.c.cmd.omega_radps) < 0.1)
    @rule(both=st.booleans())
    def thumb_at_standstill(self, both: bool) -> None:
        """A reverse request where it may open the gate: thumbs pressed at standstill,
        bar released (with one thumb a later ``lean`` sets the reverse magnitude)."""
        self.pressure = 0.0
        self.tl, self.tr = 1.0, (1.0 if both else 0.0)

    @precondition(lambda self: self.fault is None and self.now_ns >= 100 * MS)
    @rule(kind=st.sampled_from(FAULT_KINDS), side=st.sampled_from(["left", "right"]),
          channel=st.integers(0, len(CH) - 1))
    def inject_fault(self, kind: str, side: str, channel: int) -> None:
        now = self.now_ns
        self.fault = Fault(kind, now // MS, None, side, channel)
        self.fault_active = True
        self.rig.link_bus.failing = kind == "can_send_failure"
        if kind in SENSOR_VALUE_FAULTS:
            self.override = (channel, SENSOR_VALUE_FAULTS[kind])
        elif kind == "sensor_stale":
            self.frozen = True
        elif kind in DRIVE_FAULTS:
            self.sims.set_fault(DRIVE_FAULTS[kind], side)  # type: ignore[union-attr]
        elif kind == "estop":
            self.c.estop(now)

    @precondition(lambda self: self.fault_active and self.fault is not None
                  and self.fault.kind != "estop" and self.now_ns > self.fault.t0_ms * MS)
    @rule()
    def clear_fault(self) -> None:
        f = self.fault
        assert f is not None
        self.fault = Fault(f.kind, f.t0_ms, self.now_ns // MS, f.side, f.channel)
        self.fault_active = False
        self.override, self.frozen = None, False
        self.rig.link_bus.failing = False
        if f.kind in DRIVE_FAULTS:
            self.sims.clear_fault(DRIVE_FAULTS[f.kind], f.side)  # type: ignore[union-attr]

    @rule()
    def request_reset(self) -> None:
        """Ask for a reset at the next 100 Hz reset tick (latched or not)."""
        self.reset_pending = True

    # -- invariants after every step -------------------------------------------------------
    @invariant()
    def per_tick_safety(self) -> None:
        new = self.rows[self.checked:]
        prev = self.rows[self.checked - 1] if self.checked else None
        for r in new:
            _, state, vref, _, v, w, wl, wr, gate, latched = r[:10]
            assert -V_BACK_MAX_MPS - EPS <= v <= V_MAX_MPS + EPS, r
            assert abs(w) <= OMEGA_MAX_RADPS + EPS, r
            assert max(abs(wl), abs(wr)) <= WHEEL_MAX_RADPS + EPS, r
            assert not (vref < 0.0 and gate == 0.0), f"v_ref < 0 with the gate closed: {r}"
            if latched:
                assert state in STOPPING, f"latched outside FAULT/ESTOP: {r}"
            if prev is not None:
                emergency = state in STOPPING or prev[1] in STOPPING
                a = A_EMERGENCY_MPS2 if emergency else A_MAX_MPS2
                al = ALPHA_EMERGENCY_RADPS2 if emergency else ALPHA_MAX_RADPS2
                assert abs(v - prev[4]) <= a * DT + EPS, (prev, r)
                assert abs(w - prev[5]) <= al * DT + EPS, (prev, r)
            prev = r
        self.checked = len(self.rows)

    def teardown(self) -> None:
        """Every invariant of the design on the whole sequence (check_all)."""
        try:
            # let every detection and stop window that opened near the end close inside
            # the trace (a fault injected on the last tick is judged like any other)
            self.advance(TEARDOWN_MS)
            if len(self.rows) >= 2:
                check_all(self._trace())
        finally:
            self.rig.shutdown(self.now_ns)

    def _trace(self) -> Trace:
        arr = np.array(self.rows, dtype=float)
        cols = {n: arr[:, i] for i, n in enumerate(ROW_NAMES)}
        cols["t"] = np.array([r[0] for r in self.rows], dtype=np.int64)
        cols["state"] = cols["state"].astype(int)
        end = self.now_ns
        n_samples = len(self.adc.t)
        case = Case((), end // MS, self.fault, tuple(q // MS for q, *_ in self.requests), 0)
        t = np.asarray(self.adc.t, dtype=np.int64)[:n_samples]
        src = np.asarray(self.adc.src, dtype=np.int64)
        return Trace(case, cols, list(self.c.transitions), list(self.requests), t,
                     np.asarray(self.adc.rows), src, intent_times(t, src, end))


# a costly property (ci 100 examples, nightly 10,000); up to 20 rules a sequence
ControllerMachine.TestCase.settings = settings(costly(), stateful_step_count=20)
TestControllerStateful = ControllerMachine.TestCase


def test_the_machine_reaches_the_states_it_judges() -> None:
    """Non-vacuity: a fixed sequence drives forward, reverses by thumb, faults and resets."""
    m = ControllerMachine()
    try:
        m.advance(600)  # power-up and the start interlock
        assert m.c.state == S.READY
        m.lean(1.0, 0.0)
        m.advance(300)
        assert max(r[4] for r in m.rows) > 0.5
        m.release()
        m.advance(400)
        m.thumb_at_standstill(both=False)
        m.advance(50)  # past the debounce: the gate opens at standstill
        m.lean(0.5, 0.0)  # one thumb: the body sets the magnitude
        m.advance(400)
        assert min(r[4] for r in m.rows) < -0.1 and any(r[8] for r in m.rows)
        m.release()
        m.advance(300)
        m.inject_fault("sensor_nan", "left", 2)
        m.advance(50)
        assert m.c.latch.latched
        m.clear_fault()
        m.advance(300)
        m.request_reset()
        m.advance(10)
        assert m.requests and m.requests[-1][1] and not m.c.latch.latched
        m.per_tick_safety()
    finally:
        m.teardown()
    assert not math.isnan(m.rows[-1][4])
