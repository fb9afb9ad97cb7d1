"""The always-on motion rules: speed and acceleration limits, and the backward gate.

``speed.*`` (m/s, rad/s, wheel rad/s), ``accel.*`` (per tick, m/s², rad/s²; the
emergency limits while a fault is latched), ``gate.v_ref`` (no negative intent
while the gate is closed), ``gate.reverse_stop`` (reverse only decays once the
gate closes, and stops in time), ``gate.standstill`` (the gate opens only at
standstill). Streaming: :mod:`hil.checks.rules.base`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from hil.checks.base import CMD_EPS, NS_PER_S, TIME_EPS, ArgMin, CheckContext, Latency
from hil.checks.base import fmt as _f
from hil.checks.rules.base import (
    EMERGENCY_STATES,
    Chunk,
    Rule,
    Upper,
    column,
    negated,
    state_in,
    with_prev,
)
from hil.record.results import CheckResult
from hil.record.signals import Event


class SpeedRule(Rule):
    """Speed limits (m/s, rad/s, wheel rad/s)."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        lim = ctx.vehicle.limits
        # an observed command may be off by the rounding on the bus (0 in-process)
        v_eps, w_eps = CMD_EPS + ctx.cmd_error_mps, CMD_EPS + ctx.cmd_error_radps
        self.v = Upper("speed.v_max", lim.v_max_mps, "v_cmd", v_eps)
        self.back = Upper("speed.v_back_max", lim.v_back_max_mps, "-v_cmd", v_eps)
        self.w = Upper("speed.omega_max", lim.omega_max_radps, "|omega_cmd|", w_eps)
        self.wheel = Upper("speed.wheel_max", ctx.vehicle.geometry.wheel_max_radps,
                            "|wheel cmd|", CMD_EPS + ctx.cmd_error_wheel_radps)

    def feed(self, c: Chunk) -> None:
        t, v = column(c, "t_s"), column(c, "v_cmd_mps")
        wl, wr = column(c, "wheel_left_cmd_radps"), column(c, "wheel_right_cmd_radps")
        self.v.feed(t, v)
        self.back.feed(t, -v)
        self.w.feed(t, np.abs(column(c, "omega_cmd_radps")))
        self.wheel.feed(t, np.maximum(np.abs(wl), np.abs(wr)))  # np.maximum propagates NaN

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        back = negated(self.back.result(), -self.ctx.vehicle.limits.v_back_max_mps)
        return [self.v.result(), back, self.w.result(), self.wheel.result()]


class AccelRule(Rule):
    """Acceleration limits per tick (m/s², rad/s²)."""

    _QTY = (("accel.v", "v_cmd_mps"), ("accel.omega", "omega_cmd_radps"))

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.n = 0
        self.last: tuple[float, bool, float, float] | None = None  # t, emergency, v, w
        self.best = {name: ArgMin() for name, _ in self._QTY}
        self.bad = {name: 0 for name, _ in self._QTY}

    def feed(self, c: Chunk) -> None:
        t = column(c, "t_s")
        if t.size == 0:
            return
        self.n += t.size
        emerg = state_in(column(c, "state"), EMERGENCY_STATES) | (column(c, "fault_latched") > 0.5)
        cols = [column(c, col) for _, col in self._QTY]
        if self.last is not None:  # the pair across the chunk boundary
            lt, le, lv, lw = self.last
            t, emerg = np.concatenate(([lt], t)), np.concatenate(([le], emerg))
            cols = [np.concatenate(([lv], cols[0])), np.concatenate(([lw], cols[1]))]
        self.last = (float(t[-1]), bool(emerg[-1]), float(cols[0][-1]), float(cols[1][-1]))
        if t.size < 2:
            return
        pair_emerg = emerg[1:] | emerg[:-1]
        dt = np.maximum(np.diff(t), self.ctx.motion_period_ns / NS_PER_S)
        lim, ctx = self.ctx.vehicle.limits, self.ctx
        for (name, _), x, a_n, a_e, err in zip(
                self._QTY, cols, (lim.a_max_mps2, lim.alpha_max_radps2),
                (lim.a_emergency_mps2, lim.alpha_emergency_radps2),
                (ctx.cmd_error_mps, ctx.cmd_error_radps), strict=True):
            d = np.abs(np.diff(x))
            a = np.where(pair_emerg, a_e, a_n)
            margin = a * dt + (CMD_EPS + 2.0 * err) - d
            self.bad[name] += int(np.count_nonzero(~(margin >= 0)))
            self.best[name].offer(margin, _accel_at(d, a, dt, t))

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        if self.n < 2:
            return [CheckResult(name, "pass", "fewer than 2 rows") for name, _ in self._QTY]
        out = []
        for name, col in self._QTY:
            acc, bound, ti = self.best[name].payload
            if not self.best[name].value >= 0:  # type: ignore[operator]
                msg = (f"|d{col}/dt| = {_f(acc)} exceeds {_f(bound)} at t = {_f(ti)} s "
                       f"({self.bad[name]} ticks)")
                out.append(CheckResult(name, "fail", msg, ti, acc, bound))
            else:
                msg = (f"|d{col}/dt| within limits; closest {_f(acc)} of {_f(bound)} at "
                       f"t = {_f(ti)} s")
                out.append(CheckResult(name, "pass", msg, ti, acc, bound))
        return out


def _accel_at(d: np.ndarray, a: np.ndarray, dt: np.ndarray, t: np.ndarray
              ) -> Callable[[int], tuple[float, float, float]]:
    """The evidence of tick pair ``i``: |Δ|/Δt, the bound in force, the pair's time."""
    return lambda i: (float(d[i] / dt[i]), float(a[i]), float(t[i + 1]))


class GateRefRule(Rule):
    """``gate.v_ref``: no negative intent (m/s) while the backward gate is closed."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.up = Upper("gate.v_ref", 0.0, "-v_ref (gate closed)")

    def feed(self, c: Chunk) -> None:
        closed = column(c, "backward_gate") < 0.5
        self.up.feed(column(c, "t_s")[closed], -column(c, "v_ref_mps")[closed])

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        return [negated(self.up.result(), 0.0)]


class ReverseStopRule(Rule):
    """``gate.reverse_stop``: reverse (m/s) only decays once the gate closes, and stops
    in time."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.prev: tuple[float, bool] | None = None  # v, closed of the last row
        self.worse = 0
        self.first: tuple[float, float, float] | None = None  # t, v, v before
        self.lat = Latency("gate.reverse_stop", "gate closing while reversing")

    def feed(self, c: Chunk) -> None:
        t, closed, v = column(c, "t_s"), column(c, "backward_gate") < 0.5, column(c, "v_cmd_mps")
        if t.size == 0:
            return
        pv, pc = (None, None) if self.prev is None else self.prev
        v_prev = with_prev(pv, v, v[0])
        closed_prev = with_prev(pc, closed, False)
        self.prev = (float(v[-1]), bool(closed[-1]))
        worse = closed & (v < -CMD_EPS) & (v < v_prev - CMD_EPS)
        if worse.any():
            self.worse += int(worse.sum())
            if self.first is None:
                i = int(np.flatnonzero(worse)[0])
                self.first = (float(t[i]), float(v[i]), float(v_prev[i]))
        starts = np.flatnonzero(closed & ~closed_prev)
        starts = starts[v_prev[starts] < -CMD_EPS]
        allow = (np.abs(v_prev[starts]) / self.ctx.vehicle.limits.a_max_mps2
                 + self.ctx.motion_period_ns / NS_PER_S)
        self.lat.feed(t, starts, allow, (v >= -CMD_EPS) | ~closed)

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        if self.first is not None:
            t, v, v0 = self.first
            msg = (f"gate closed, v_cmd went from {_f(v0)} to {_f(v)} m/s at t = {_f(t)} s "
                   f"(more negative; {self.worse} ticks)")
            return [CheckResult("gate.reverse_stop", "fail", msg, t, v, v0)]
        return [self.lat.result()]


class StandstillRule(Rule):
    """The backward gate opens only at standstill (m/s, rad/s). Carries the rows of the
    last look-back window (one intent and one motion period) across chunks."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.look_s = (ctx.intent_period_ns + ctx.motion_period_ns) / NS_PER_S + TIME_EPS
        self.tail: dict[str, np.ndarray] | None = None
        self.opens = 0
        self.t_first: float | None = None
        self.fail: CheckResult | None = None

    def feed(self, c: Chunk) -> None:
        s = self.ctx.vehicle.safety
        t = column(c, "t_s")
        if t.size == 0:
            return
        v, w = np.abs(column(c, "v_cmd_mps")), np.abs(column(c, "omega_cmd_radps"))
        gate = column(c, "backward_gate") > 0.5
        now = {"t": t, "v": v, "w": w, "g": gate}
        k0 = 0
        if self.tail is not None:
            k0 = self.tail["t"].size
            now = {k: np.concatenate((self.tail[k], x)) for k, x in now.items()}
        t, v, w, g = now["t"], now["v"], now["w"], now["g"]
        keep = max(0, min(int(np.searchsorted(t, t[-1] - self.look_s)), t.size - 1))
        self.tail = {k: x[keep:].copy() for k, x in now.items()}  # not a view of the chunk
        opens = np.flatnonzero(g[1:] & ~g[:-1]) + 1
        opens = opens[opens >= max(k0, 1)]
        if opens.size == 0:
            return
        self.opens += int(opens.size)
        if self.t_first is None:
            self.t_first = float(t[opens[0]])
        if self.fail is not None:
            return
        still = (v < s.standstill_v_mps + CMD_EPS) & (w < s.standstill_omega_radps + CMD_EPS)
        firsts = np.searchsorted(t, t[opens] - self.look_s)
        for i, lo in zip(opens, firsts, strict=True):
            if not still[lo:i].any():
                k = lo + int(np.argmin(v[lo:i])) if i > lo else i
                msg = (f"gate opened at t = {_f(t[i])} s with v_cmd = {_f(v[k])} m/s, "
                       f"omega_cmd = {_f(w[k])} rad/s (standstill: below "
                       f"{_f(s.standstill_v_mps)} m/s, {_f(s.standstill_omega_radps)} rad/s)")
                self.fail = CheckResult("gate.standstill", "fail", msg, float(t[i]),
                                        float(v[k]), s.standstill_v_mps)
                return

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        if self.fail is not None:
            return [self.fail]
        if self.opens == 0:
            return [CheckResult("gate.standstill", "pass", "the gate never opened")]
        return [CheckResult("gate.standstill", "pass",
                            f"the gate opened {self.opens} time(s), each at standstill",
                            self.t_first, None, self.ctx.vehicle.safety.standstill_v_mps)]


__all__ = ["AccelRule", "GateRefRule", "ReverseStopRule", "SpeedRule", "StandstillRule"]
