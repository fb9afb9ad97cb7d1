"""The always-on link rule: one velocity command frame per drive per motion tick (ODrive
Set_Input_Vel, CiA 402 RPDO1), and jitter.

``cycle.frames`` (exactly one command frame to each drive in every tick of
WAIT_NEUTRAL, READY or DRIVING after the first) and, in wall-clock mode,
``cycle.jitter`` (the motion loop's p99 jitter, ns, against its bound).
Streaming: :mod:`hil.checks.rules.base`.

A ``dut_freeze`` (process mode: the bench stops the program with SIGSTOP and resumes
it with SIGCONT) can land between a tick's two sends: that tick's first frame goes out
before the freeze, its second after the resume. The bench's SIGKILL (``dut_kill_s``)
can too: the first frame goes out, the second never. The ticks within
:data:`FREEZE_CUT_TICKS` motion periods (plus the run's time tolerance) of any of those
instants were cut by the bench, not by the program: they are counted in the detail and
not judged; every other tick is.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from firmware_bridge.states import ControllerState as S
from hil.checks.base import CheckContext
from hil.checks.base import fmt as _f
from hil.checks.rules.base import CYCLE_STATES, Chunk, Rule, column, state_in, with_prev
from hil.record.results import CheckResult
from hil.record.signals import Event

#: jitter bound used in wall-clock mode when the context gives none: this fraction of T
DEFAULT_JITTER_FRACTION = 0.25
#: the motion periods after the bench's SIGSTOP, SIGCONT or SIGKILL whose ticks it cut
#: (the signal is sent within one period of the scenario's instant; the cut tick's
#: frames fall in that period or the next)
FREEZE_CUT_TICKS = 2
#: how a check's detail names the ticks :func:`bench_cut_windows` leaves out
CUT_TEXT = "cut by the bench's SIGSTOP/SIGCONT/SIGKILL not judged"


def bench_cut_windows(ctx: CheckContext) -> list[tuple[float, float]]:
    """The ``[from, to)`` intervals (s) of the ticks the bench cut: a ``dut_freeze`` of
    ``ctx`` (its SIGSTOP and SIGCONT) and ``ctx.bench_cuts_s`` (its SIGKILL); from the
    instant (less the run's time tolerance) for :data:`FREEZE_CUT_TICKS` periods (and
    the tolerance), less a nanosecond (the tick after them is judged)."""
    span = FREEZE_CUT_TICKS * ctx.motion_period_ns / 1e9 + ctx.time_tolerance_s - 1e-9
    instants = [at for f in ctx.faults if f.kind == "dut_freeze"
                for at in (f.t_s, f.until_s) if at is not None]
    return [(at - ctx.time_tolerance_s, at + span) for at in (*instants, *ctx.bench_cuts_s)]


class CycleRule(Rule):
    """One velocity command frame per drive per motion tick (ODrive Set_Input_Vel, CiA 402
    RPDO1); jitter (ns) in wall-clock mode."""

    def __init__(self, ctx: CheckContext) -> None:
        super().__init__(ctx)
        self.prev_live: bool | None = None
        self.live = self.bad = self.cut = 0
        self.cut_windows = bench_cut_windows(ctx)
        self.first: tuple[float, str, float, int] | None = None  # t, side, frames, state

    def feed(self, c: Chunk) -> None:
        t, st = column(c, "t_s"), column(c, "state")
        if t.size == 0:
            return
        fl, fr = column(c, "cmd_frames_left"), column(c, "cmd_frames_right")
        in_states = state_in(st, CYCLE_STATES)
        live = in_states & with_prev(self.prev_live, in_states, False)
        self.prev_live = bool(in_states[-1])
        self.live += int(live.sum())
        bad = live & ((fl != 1) | (fr != 1))
        for lo, hi in self.cut_windows:
            cut = bad & (t >= lo) & (t < hi)
            self.cut += int(cut.sum())
            bad &= ~cut
        if bad.any():
            self.bad += int(bad.sum())
            if self.first is None:
                i = int(np.flatnonzero(bad)[0])
                side, got = ("left", fl[i]) if fl[i] != 1 else ("right", fr[i])
                self.first = (float(t[i]), side, float(got), int(st[i]))

    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        ctx = self.ctx
        if self.first is not None:
            t, side, got, st = self.first
            msg = (f"{_f(got)} velocity command frames to the {side} drive in the tick at t = "
                   f"{_f(t)} s (state {S(st).name}; {self.bad} bad ticks)")
            out = [CheckResult("cycle.frames", "fail", msg, t, got, 1.0)]
        else:
            cut = f" ({self.cut} ticks {CUT_TEXT})" if self.cut else ""
            out = [CheckResult("cycle.frames", "pass",
                               f"exactly one command per drive in each of {self.live - self.cut} ticks"
                               f"{cut}", None, 1.0, 1.0)]
        if ctx.realtime:
            bound = ctx.jitter_bound_ns
            if bound is None:
                bound = DEFAULT_JITTER_FRACTION * ctx.motion_period_ns
            j = ctx.jitter_p99_ns
            if j is None:
                out.append(CheckResult("cycle.jitter", "fail", "no loop statistics recorded",
                                       None, None, bound))
            else:
                ok = j <= bound
                msg = f"motion loop jitter p99 {_f(j)} ns {'<=' if ok else '>'} {_f(bound)} ns"
                out.append(CheckResult("cycle.jitter", "pass" if ok else "fail", msg, None, j,
                                       bound))
        return out


__all__ = ["CUT_TEXT", "DEFAULT_JITTER_FRACTION", "FREEZE_CUT_TICKS", "CycleRule", "bench_cut_windows"]
