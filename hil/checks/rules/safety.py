"""The always-on safety-chain rules: start interlock, stops, watchdog reaction and cause.

``interlock.start`` (no motion until neutral was held after t = 0 and each reset),
``stop.release`` / ``stop.fault`` (stop latency, s, after a release and after a
fault; the command stays zero while latched), ``watchdog.reaction`` (each injected
fault latches in time) and ``watchdog.cause`` (it latches a cause of its kind:
:data:`EXPECTED_CAUSES`). Streaming: :mod:`hil.checks.rules.base`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace

import numpy as np

from firmware_bridge.faults import FaultKind
from firmware_bridge.states import ControllerState as S
from hil.checks.base import NS_PER_S, TIME_EPS, CheckContext, Latency, TickClock
from hil.checks.base import fmt as _f
from hil.checks.rules.base import Chunk, Rule, column, with_prev, zero_cmd
from hil.record.results import CheckResult
from hil.record.signals import Event


class InterlockRule(Rule):
    """Start interlock: no motion until neutral has been held (s) after t = 0 and each
    reset. Carries the current epoch's and below-neutral run's start times, whether
    the epoch is still unarmed, and the epochs waiting for their first armed row."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.n = 0
        self.prev_below = False
        self.prev_unlatched = False
        self.t_run = 0.0     # start of the current below-neutral run (s)
        self.t_epoch = 0.0   # start of the current epoch (s)
        self.in_region = True
        self.arms: list[float | None] = []  # per epoch: the first armed row at or after it
        self.waiting = 0    # epochs (the last ones) whose arm is still to come
        self.bad = 0
        self.first: tuple[float, int, float, float] | None = None  # t, state, v, w

    def feed(self, c: Chunk) -> None:
        t = column(c, "t_s")
        n = t.size
        if n == 0:
            return
        v, w, st = column(c, "v_cmd_mps"), column(c, "omega_cmd_radps"), column(c, "state")
        idx = np.arange(n)
        below = column(c, "pressure") < self.ctx.p_neutral
        unlatched = (1.0 - column(c, "fault_latched")) > 0.5
        prev_b = with_prev(self.prev_below, below, False)
        prev_u = with_prev(self.prev_unlatched, unlatched, True)
        is_epoch = unlatched & ~prev_u  # a fault reset (latched 1 -> 0)
        if self.n == 0:
            is_epoch[0] = True  # t = 0 starts the first epoch
        run_i = np.maximum.accumulate(np.where(below & ~prev_b, idx, -1))
        ep_i = np.maximum.accumulate(np.where(is_epoch, idx, -1))
        t_run = np.where(run_i >= 0, t[np.maximum(run_i, 0)], self.t_run)
        t_ep = np.where(ep_i >= 0, t[np.maximum(ep_i, 0)], self.t_epoch)
        hold = self.ctx.vehicle.safety.neutral_hold_s - self.ctx.motion_period_ns / NS_PER_S \
            - TIME_EPS
        armed = below & (t - np.maximum(t_run, t_ep) >= hold)
        arm_i = np.maximum.accumulate(np.where(armed, idx, -1))
        region = np.where(ep_i >= 0, arm_i < ep_i, self.in_region & (arm_i < 0))
        moving = ~zero_cmd(v, w) | (st == int(S.DRIVING))
        bad = region & moving
        if bad.any():
            self.bad += int(bad.sum())
            if self.first is None:
                i = int(np.flatnonzero(bad)[0])
                self.first = (float(t[i]), int(st[i]), float(v[i]), float(w[i]))
        armed_at = np.flatnonzero(armed)
        if self.waiting and armed_at.size:
            t_arm = float(t[armed_at[0]])
            for k in range(len(self.arms) - self.waiting, len(self.arms)):
                self.arms[k] = t_arm
            self.waiting = 0
        for e in np.flatnonzero(is_epoch):
            pos = int(np.searchsorted(armed_at, e))
            if pos < armed_at.size:
                self.arms.append(float(t[armed_at[pos]]))
            else:
                self.arms.append(None)
                self.waiting += 1
        self.n += n
        self.prev_below, self.prev_unlatched = bool(below[-1]), bool(unlatched[-1])
        self.t_run, self.t_epoch = float(t_run[-1]), float(t_ep[-1])
        self.in_region = bool(region[-1])

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        name = "interlock.start"
        if self.n == 0:
            return [CheckResult(name, "pass", "no rows")]
        if self.first is not None:
            t, st, v, w = self.first
            msg = (
                f"before neutral was held {_f(self.ctx.vehicle.safety.neutral_hold_s)} s: state "
                f"{S(st).name}, v_cmd = {_f(v)}, omega_cmd = {_f(w)} at t = {_f(t)} s "
                f"({self.bad} rows)"
            )
            return [CheckResult(name, "fail", msg, t, float(max(abs(v), abs(w))), 0.0)]
        armed_at = [f"{_f(a)} s" for a in self.arms if a is not None]
        msg = (f"{len(self.arms)} interlock epoch(s) with zero command until armed "
               f"(armed at {', '.join(armed_at) or 'never'})")
        return [CheckResult(name, "pass", msg, self.arms[0], 0.0, 0.0)]


class StopsRule(Rule):
    """Stop latency after release (a_max) and after a fault (a_emergency), in s; once
    stopped after a fault, the command stays zero while it is latched. In a wall-clock
    run, and in its capture (``CheckContext.ticks_run_clock``), a latency is timed on the
    motion ticks that ran (:class:`TickClock`): a tick the host lost is
    ``cycle.jitter``'s failure, not the stop's; the count is named."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.prev: tuple[float, float, bool, bool] | None = None  # v, w, unactive, latched
        self.release = Latency("stop.release", "release")
        self.fault = Latency("stop.fault", "fault latch")
        # a wall-clock loop's stops are timed on the ticks that ran (TickClock)
        self.clock = TickClock(ctx.motion_period_ns) if ctx.ticks_run_clock else None
        self.latch = False       # inside a latch (after its rise, before its reset)
        self.zeroed = False      # that latch has seen the zero command
        self.moved: tuple[float, float] | None = None  # first non-zero after zero: t, |cmd|

    def feed(self, c: Chunk) -> None:
        t = column(c, "t_s")
        n = t.size
        if n == 0:
            return
        lim, T = self.ctx.vehicle.limits, self.ctx.motion_period_ns / NS_PER_S
        v, w = column(c, "v_cmd_mps"), column(c, "omega_cmd_radps")
        zero = zero_cmd(v, w)
        active, latched = column(c, "intent_active"), column(c, "fault_latched") > 0.5
        unactive = (1.0 - active) > 0.5
        pv, pw, pu, pl = (None, None, None, None) if self.prev is None else self.prev
        v_prev, w_prev = with_prev(pv, v, v[0]), with_prev(pw, w, w[0])
        self.prev = (float(v[-1]), float(w[-1]), bool(unactive[-1]), bool(latched[-1]))
        rel = np.flatnonzero(unactive & ~with_prev(pu, unactive, True))
        # A body release while the backward gate is open is not a release of the
        # command: with both thumbs the thumbs hold reverse (docs/design.md, the control law), and the
        # gate's closing is checked by gate.reverse_stop.
        rel = rel[column(c, "backward_gate")[rel] < 0.5]
        tol2 = 2.0 * self.ctx.time_tolerance_s  # both ends of a latency are observed times
        ran = None if self.clock is None else self.clock.ticks_run_time(t)
        allow = (np.maximum(np.abs(v_prev[rel]) / lim.a_max_mps2,
                            np.abs(w_prev[rel]) / lim.alpha_max_radps2)
                 + self.ctx.intent_period_ns / NS_PER_S + T + tol2)
        self.release.feed(t, rel, allow, zero | (active > 0.5), ran)
        latched_prev = with_prev(pl, latched, False)
        rise = latched & ~latched_prev  # a latched first row counts as a rise
        flt = np.flatnonzero(rise)
        allow = np.maximum(np.abs(v_prev[flt]) / lim.a_emergency_mps2,
                           np.abs(w_prev[flt]) / lim.alpha_emergency_radps2) + T + tol2
        self.fault.feed(t, flt, allow, zero, ran)
        self._hold(t, v, w, zero, rise, ~latched & latched_prev)

    def _hold(self, t: np.ndarray, v: np.ndarray, w: np.ndarray, zero: np.ndarray,
              rise: np.ndarray, reset: np.ndarray) -> None:
        """Rows of a latch after its first zero command must stay zero until its reset."""
        if self.moved is not None:
            return
        idx = np.arange(t.size)
        last_rise = np.maximum.accumulate(np.where(rise, idx, -1))
        last_reset = np.maximum.accumulate(np.where(reset, idx, -1))
        last_zero = np.maximum.accumulate(np.where(zero, idx, -1))
        inside = np.where(last_rise > last_reset, True,
                          (last_rise < 0) & (last_reset < 0) & self.latch)
        seen = np.where(last_rise >= 0, last_zero >= last_rise,
                        self.zeroed | (last_zero >= 0))
        bad = inside & seen & ~zero
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            self.moved = (float(t[i]), float(max(abs(v[i]), abs(w[i]))))
        self.latch, self.zeroed = bool(inside[-1]), bool(inside[-1] and seen[-1])

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        fault = self.fault.result()
        if fault.passed and self.fault.n and self.moved is not None:
            t, mag = self.moved
            msg = f"command moved again while the fault was latched: {_f(mag)} at t = {_f(t)} s"
            fault = CheckResult("stop.fault", "fail", msg, t, mag, 0.0)
        out = [self.release.result(), fault]
        if self.clock is not None and self.clock.lost_ticks:
            lost = self.clock.lost_ticks
            # a run knows its ticks; a capture only sees ticks without any frame (the
            # loop's skipped ones, and a start-up's that sent nothing)
            note = (f" (timed on the ticks that ran: {lost} motion tick(s) lost by the "
                    "host in the run, judged by cycle.jitter)" if self.ctx.realtime else
                    f" (timed on the ticks that ran: {lost} motion tick(s) without a frame "
                    "in the capture taken as skipped by the loop)")
            # only where a latency was timed
            out = [replace(r, detail=r.detail + note) if lat.n else r
                   for r, lat in zip(out, (self.release, self.fault), strict=True)]
        return out



class WatchdogRule(Rule):
    """Each injected fault with a reaction bound latches a fault in time (s): per
    fault, the first row at or after its injection and the first latched row at or
    after that one."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.faults = [f for f in ctx.faults if f.reaction_s is not None]
        self.start: list[float | None] = [None] * len(self.faults)  # t of the start row
        self.done: list[float | None] = [None] * len(self.faults)
        self.t_end: float | None = None

    def feed(self, c: Chunk) -> None:
        t = column(c, "t_s")
        if t.size == 0 or not self.faults:
            return
        self.t_end = float(t[-1])
        latched = np.flatnonzero(column(c, "fault_latched") > 0.5)
        for j, f in enumerate(self.faults):
            if self.done[j] is not None:
                continue
            if self.start[j] is None:
                s = int(np.searchsorted(t, f.t_s))
                if s >= t.size:
                    continue
                self.start[j] = float(t[s])
            else:
                s = 0
            pos = int(np.searchsorted(latched, s))
            if pos < latched.size:
                self.done[j] = float(t[latched[pos]])

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        name = "watchdog.reaction"
        if not self.faults or self.t_end is None:
            return [CheckResult(name, "pass", "no injected fault with a reaction bound")]
        lat = Latency(name, "injected fault")
        for f, t0, done in zip(self.faults, self.start, self.done, strict=True):
            if t0 is None:
                continue  # injected after the last row: nothing to judge
            assert f.reaction_s is not None
            # measured from the first row at or after the injection
            allow = (f.t_s + f.reaction_s + self.ctx.motion_period_ns / NS_PER_S
                     + self.ctx.time_tolerance_s - t0)
            lat.add(t0, allow, done, self.t_end)
        r = lat.result()
        kinds = ", ".join(sorted({f.kind for f in self.faults}))
        return [CheckResult(r.name, r.verdict, f"{r.detail} [{kinds}]", r.t_s, r.value, r.bound)]


K = FaultKind
#: scenario fault kind -> the fault kinds the controller may latch for it
EXPECTED_CAUSES: dict[str, frozenset[FaultKind]] = {
    "sensor_nan": frozenset({K.SENSOR_NAN}),
    "sensor_out_of_range": frozenset({K.SENSOR_OUT_OF_RANGE, K.SENSOR_SATURATED}),
    "sensor_stale": frozenset({K.SENSOR_STALE, K.SENSOR_NO_SAMPLE}),
    "sensor_stuck": frozenset({K.SENSOR_STUCK}),
    "drive_silent": frozenset({K.DRIVE_HEARTBEAT_MISSING, K.DRIVE_FEEDBACK_MISSING}),
    "drive_no_feedback": frozenset({K.DRIVE_FEEDBACK_MISSING}),
    "drive_error": frozenset({K.DRIVE_ERROR}),
    "can_send_failure": frozenset({K.CAN_SEND_FAILED}),
    "rogue_sender": frozenset({K.CAN_FOREIGN_COMMAND, K.CAN_SECOND_CONTROLLER}),
    # CiA 402: an EMCY marks the drive faulted (the watchdog's drive error)
    "drive_emcy": frozenset({K.DRIVE_ERROR, K.DRIVE_EMERGENCY}),
    "drive_heartbeat_stop": frozenset({K.DRIVE_HEARTBEAT_MISSING}),
    "drive_stays_disabled": frozenset({K.DRIVE_STARTUP_FAILED}),
    "drive_sdo_abort": frozenset({K.DRIVE_SDO_ABORT}),
    "drive_wrong_mode": frozenset({K.DRIVE_MODE_MISMATCH}),
    "drive_rpdo_timeout": frozenset({K.DRIVE_EMERGENCY, K.DRIVE_ERROR}),
    # a third node's NMT command is a foreign frame on the master's own NMT id (caught
    # on arrival); the drive's boot-up then says it is not running
    "drive_nmt_reset": frozenset({K.CAN_FOREIGN_COMMAND, K.DRIVE_NOT_RUNNING}),
}


class FaultCauseRule(Rule):
    """Each injected fault with a reaction bound latched a fault of its kind (from the
    run's events; no signal rows)."""

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        return [fault_cause_result(events, self.ctx)]


def fault_cause_result(events: Iterable[Event], ctx: CheckContext) -> CheckResult:
    """``watchdog.cause`` over a run's events (their typed fault causes)."""
    name = "watchdog.cause"
    faults = [f for f in ctx.faults if f.reaction_s is not None and f.kind in EXPECTED_CAUSES]
    latched = [(e.t_s, e.fault) for e in events if e.fault is not None]
    judged = 0
    for f in faults:
        assert f.reaction_s is not None
        end = f.t_s + f.reaction_s + ctx.motion_period_ns / NS_PER_S + TIME_EPS
        first = next((c for t, c in latched if f.t_s - TIME_EPS <= t <= end), None)
        if first is None:
            continue  # none in the window: watchdog.reaction judges the latency
        judged += 1
        want = EXPECTED_CAUSES[f.kind]
        if first.kind not in want:
            names = ", ".join(sorted(k.name.lower() for k in want))
            return CheckResult(name, "fail", f"{f.kind} at t = {_f(f.t_s)} s latched "
                               f"{first.kind.name.lower()} ({first}), expected {names}", f.t_s)
    if not faults:
        return CheckResult(name, "pass", "no injected fault with an expected cause")
    rest = "" if judged == len(faults) else " (the others: no new latch to judge)"
    return CheckResult(name, "pass", f"{judged} of {len(faults)} injected fault(s) latched a "
                       f"cause of their kind{rest}")


__all__ = ["EXPECTED_CAUSES", "FaultCauseRule", "InterlockRule", "StopsRule", "WatchdogRule",
           "fault_cause_result"]
