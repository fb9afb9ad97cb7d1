"""``stop.distance``: how far and how long the plant rolls after every stop.

A stop starts at each latched fault (``fault_latched`` 0→1, a stop request or an
emergency stop included: both latch) and at each release of the bar
(``intent_active`` 1→0 with the backward gate closed and no fault latched, as
``stop.release``). From that row the plant's forward speed (from the measured wheel
speeds, :func:`firmware_bridge.kinematics.body_speeds`) is integrated (trapezoids,
``|v|``) until the first row at standstill (``|v| < standstill_v_mps`` and ``|ω| <
standstill_omega_radps`` of the vehicle file). Each stop's distance (m) and time (s)
are judged against the bounds of :mod:`hil.checks.stopping`, from the command on the
row before the start and the plant's speed on its row: the emergency deceleration
(``a_emergency_mps2``, ``alpha_emergency_radps2``) after a fault, ``a_max_mps2``,
``alpha_max_radps2`` after a release (the ramp the controller is bound to).

A stop that ends before standstill (a release's rider presses again, a fault is reset,
a release is overtaken by a fault, which starts its own stop) is judged on the distance
it rolled, not its time; one still rolling when the run ends passes if its time
bound had not passed yet ("run ended"). The result's value is the longest stopping
distance (m) with its bound; on a fail the first worst violation.
Streaming (:mod:`hil.checks.rules.base`): the distance is carried as a running sum.

In a wall-clock run, and in its capture (``CheckContext.ticks_run_clock``), a stop is
judged on the motion ticks that ran, as ``stop.release`` is (:class:`TickClock`): the
controller's ramp steps once per tick run, so while the host has lost the loop's ticks
the drives roll on at the last command. That distance (each row's share of its interval
that was lost periods) and that time are the host's timing failure, judged by
``cycle.jitter`` and the overrun checks, and are not counted; the result names them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hil.checks.base import NS_PER_S, TIME_EPS, CheckContext, TickClock
from hil.checks.base import fmt as _f
from hil.checks.rules.base import Chunk, Rule, column, with_prev
from hil.checks.stopping import coasting_bounds, controlled_bounds
from hil.record.results import CheckResult
from hil.record.signals import Event

NAME = "stop.distance"
#: fault families that may leave a drive out of the controller's hands (it coasts)
_COASTING = frozenset({"drive", "can"})


@dataclass(slots=True)
class Stop:
    """One stop: why (``fault`` or ``release``), when (s), where the running distance
    stood (m), the plant's speeds on its row and the command on the row before (m/s,
    rad/s); once over, how far (m) and how long (s) it rolled, and its bounds."""

    why: str
    t0_s: float
    d0_m: float
    v_plant_mps: float
    w_plant_radps: float
    v_cmd_mps: float
    w_cmd_radps: float
    distance_m: float | None = None
    time_s: float | None = None   # None: over before standstill (or still rolling)
    ended: str = ""               # "" at standstill, else why it was judged early
    bound_m: float = math.inf
    bound_s: float = math.inf
    coast: bool = False           # judged as coasting (the drives out of the controller's hands)
    t0_ran_s: float = 0.0         # its start on the ticks-run clock (s)
    d0_lost_m: float = 0.0        # the running distance rolled in lost ticks, at its start
    lost_m: float = 0.0           # rolled in lost ticks during the stop (m; not counted)

    @property
    def failed(self) -> bool:
        """Over its distance bound, or at standstill later than its time bound."""
        assert self.distance_m is not None
        return (not self.distance_m <= self.bound_m  # NaN (a speed unknown) fails
                or (self.time_s is not None and not self.time_s <= self.bound_s + TIME_EPS))


class StopDistanceRule(Rule):
    """Distance (m) and time (s) to standstill after each fault latch and release."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.n = 0
        # t, x, y, heading, v_c, w_c, unactive, latched, periods lost up to it (s)
        self.prev: tuple[float, ...] | None = None
        self.dist_m = 0.0      # running distance at the previous row (the ticks that ran)
        self.lost_m = 0.0      # running distance rolled in lost ticks at the previous row
        # a wall-clock loop's stops are judged on the ticks that ran (TickClock)
        self.clock = TickClock(ctx.motion_period_ns) if ctx.ticks_run_clock else None
        self.ran_end: float | None = None  # the last row's time on the ticks-run clock
        self.open: Stop | None = None
        self.done: list[Stop] = []
        geo, saf = ctx.vehicle.geometry, ctx.vehicle.safety
        self._r, self._track = geo.wheel_radius_m, geo.track_m
        self._vs, self._ws = saf.standstill_v_mps, saf.standstill_omega_radps

    def feed(self, c: Chunk) -> None:
        t = column(c, "t_s")
        n = t.size
        if n == 0:
            return
        x, y, h = column(c, "x_m"), column(c, "y_m"), column(c, "heading_rad")
        pt, px, py, ph, pvc, pwc, pu, pl, plost = (None,) * 9 if self.prev is None else self.prev
        ran = t if self.clock is None else self.clock.ticks_run_time(t)
        lost_up_to = t - ran  # periods lost up to each row (s)
        dt = t - with_prev(pt, t, t[0])
        ds = np.hypot(x - with_prev(px, x, x[0]), y - with_prev(py, y, y[0]))
        dh = np.abs(np.remainder(h - with_prev(ph, h, h[0]) + math.pi, 2.0 * math.pi) - math.pi)
        with np.errstate(divide="ignore", invalid="ignore"):
            v_p = np.where(dt > 0, ds / dt, 0.0)  # the plant's speed over the row before
            w_p = np.where(dt > 0, dh / dt, 0.0)
            # the share of each row's interval that was periods the loop lost
            lost_frac = np.where(
                dt > 0, np.clip((lost_up_to - with_prev(plost, lost_up_to, 0.0)) / dt, 0.0, 1.0),
                0.0)
        still = (v_p < self._vs) & (w_p < self._ws)
        ds_lost = ds * lost_frac
        # as running sums: the distance on the ticks that ran, and that rolled in lost ones
        dist = np.cumsum(np.concatenate(([self.dist_m], ds - ds_lost)))[1:]
        lost = np.cumsum(np.concatenate(([self.lost_m], ds_lost)))[1:]
        v_c, w_c = column(c, "v_cmd_mps"), column(c, "omega_cmd_radps")
        latched = column(c, "fault_latched") > 0.5
        unactive = (1.0 - column(c, "intent_active")) > 0.5
        gate = column(c, "backward_gate") > 0.5
        vc_prev, wc_prev = with_prev(pvc, v_c, v_c[0]), with_prev(pwc, w_c, w_c[0])
        rise = latched & ~with_prev(pl, latched, False)
        release = unactive & ~with_prev(pu, unactive, True) & ~gate & ~latched
        reset = ~latched & with_prev(pl, latched, False)
        resume = ~unactive
        starts = np.flatnonzero(rise | release)
        i = 0
        for s in [*starts.tolist(), n]:
            if self.open is not None:
                self._advance(ran, dist, lost, still, reset, resume, i, s)
            if s == n:
                break
            if self.open is not None:  # a fault overtakes a release still rolling
                self._close(self.open, float(dist[s]), float(lost[s]), None,
                            "overtaken by a fault")
            self.open = Stop("fault" if rise[s] else "release", float(t[s]), float(dist[s]),
                             float(v_p[s]), float(w_p[s]), float(vc_prev[s]), float(wc_prev[s]),
                             t0_ran_s=float(ran[s]), d0_lost_m=float(lost[s]))
            i = s
        self.n += n
        self.ran_end = float(ran[-1])
        self.dist_m, self.lost_m = float(dist[-1]), float(lost[-1])
        self.prev = (float(t[-1]), float(x[-1]), float(y[-1]), float(h[-1]), float(v_c[-1]),
                     float(w_c[-1]), bool(unactive[-1]), bool(latched[-1]),
                     float(lost_up_to[-1]))

    def _advance(self, ran: np.ndarray, dist: np.ndarray, lost: np.ndarray, still: np.ndarray,
                 reset: np.ndarray, resume: np.ndarray, lo: int, hi: int) -> None:
        """Close the open stop on its first standstill (or early end) in rows [lo, hi);
        ``ran``: the rows' times on the ticks that ran."""
        stop = self.open
        assert stop is not None
        early = reset if stop.why == "fault" else resume
        s_i = _first(still, lo, hi)
        e_i = _first(early, lo, hi)
        if s_i is not None and (e_i is None or s_i <= e_i):
            self._close(stop, float(dist[s_i]), float(lost[s_i]),
                        float(ran[s_i]) - stop.t0_ran_s, "")
        elif e_i is not None:
            why = "the fault was reset" if stop.why == "fault" else "the rider pressed again"
            self._close(stop, float(dist[e_i]), float(lost[e_i]), None, why)

    def _close(self, stop: Stop, d_m: float, lost_m: float, time_s: float | None,
               ended: str) -> None:
        stop.distance_m, stop.time_s, stop.ended = d_m - stop.d0_m, time_s, ended
        stop.lost_m = lost_m - stop.d0_lost_m
        self.done.append(stop)
        self.open = None

    def _bound(self, stop: Stop, events: Sequence[Event]) -> None:
        """Set a stop's bounds: controlled (after a release, or a fault whose cause
        leaves the drives in the controller's hands), else coasting (a drive or link
        fault, or no cause known at its time)."""
        ctx, lim = self.ctx, self.ctx.vehicle.limits
        T = ctx.motion_period_ns / NS_PER_S
        tol2 = 2.0 * ctx.time_tolerance_s  # both ends of a stop are observed times
        fault = stop.why == "fault"
        if fault:
            near = [e.fault for e in events if e.fault is not None
                    and abs(e.t_s - stop.t0_s) <= T + ctx.time_tolerance_s + TIME_EPS]
            stop.coast = not near or near[0].family in _COASTING
        args = (stop.v_cmd_mps, stop.w_cmd_radps, stop.v_plant_mps, stop.w_plant_radps)
        still = (self._vs, self._ws, ctx.stopping)
        if stop.coast:
            delay = T + ctx.vehicle.drive.command_watchdog_s + tol2
            stop.bound_m, stop.bound_s = coasting_bounds(*args, delay, *still)
        elif fault:
            stop.bound_m, stop.bound_s = controlled_bounds(
                *args, lim.a_emergency_mps2, lim.alpha_emergency_radps2, T + tol2, *still)
        else:
            stop.bound_m, stop.bound_s = controlled_bounds(
                *args, lim.a_max_mps2, lim.alpha_max_radps2,
                T + ctx.intent_period_ns / NS_PER_S + tol2, *still)

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        stops = list(self.done)
        if self.open is not None:
            stops.append(self.open)
        for st in stops:
            self._bound(st, events)
        note = ""
        if self.open is not None:
            o = self.open
            assert self.ran_end is not None
            o.distance_m = self.dist_m - o.d0_m
            o.lost_m = self.lost_m - o.d0_lost_m
            if self.ran_end - o.t0_ran_s > o.bound_s + TIME_EPS:
                o.time_s = math.inf  # not at standstill within its bound
            else:
                o.ended, note = "run ended", " (the last still rolling when the run ended)"
        if not stops:
            return [CheckResult(NAME, "pass", "no stop in the run")]
        lost_m = sum(st.lost_m for st in stops)
        ran_note = (f" (on the ticks that ran: {_f(lost_m)} m rolled in motion ticks lost by "
                    "the host during the stops not counted, judged by cycle.jitter)"
                    if lost_m > 0.0 else "")
        bad = [s for s in stops if s.failed]
        if bad:
            w = max(bad, key=lambda s: (s.distance_m or 0.0) - s.bound_m)
            assert w.distance_m is not None
            took = ("not at standstill by the end" if w.time_s == math.inf
                    else "" if w.time_s is None else f"standstill after {_f(w.time_s)} s")
            msg = (f"{w.why} at t = {_f(w.t0_s)} s: rolled {_f(w.distance_m)} m (bound "
                   f"{_f(w.bound_m)} m){', ' + took if took else ''} (time bound "
                   f"{_f(w.bound_s)} s; {len(bad)} of {len(stops)} stop(s))")
            return [CheckResult(NAME, "fail", msg + ran_note, w.t0_s, w.distance_m, w.bound_m)]
        far = max(stops, key=lambda s: s.distance_m or 0.0)
        timed = [s for s in stops if s.time_s is not None]
        slow = max(timed, key=lambda s: s.time_s or 0.0) if timed else None
        assert far.distance_m is not None
        msg = (f"{len(stops)} stop(s) within bounds; longest {_f(far.distance_m)} m of "
               f"{_f(far.bound_m)} m ({far.why} at t = {_f(far.t0_s)} s)")
        if slow is not None:
            assert slow.time_s is not None
            msg += (f"; slowest to standstill {_f(slow.time_s)} s of {_f(slow.bound_s)} s "
                    f"({slow.why} at t = {_f(slow.t0_s)} s)")
        return [CheckResult(NAME, "pass", msg + note + ran_note, far.t0_s, far.distance_m,
                            far.bound_m)]


def _first(mask: np.ndarray, lo: int, hi: int) -> int | None:
    """The first index in [lo, hi) where ``mask`` holds, or None."""
    hit = np.flatnonzero(mask[lo:hi])
    return int(hit[0]) + lo if hit.size else None


__all__ = ["NAME", "Stop", "StopDistanceRule"]
