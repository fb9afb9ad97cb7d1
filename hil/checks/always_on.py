"""The always-on checks of every run (docs/design.md, the safety chain and the bench), over a Signals table.

Every check is a streaming rule (docs/memory.md): fed the per-motion-tick table
(:mod:`hil.record.signals`) in chunks of rows, vectorised numpy within a chunk, O(1)
state carried across chunk boundaries, and it yields a :class:`CheckResult` with
its evidence:
the worst (or first) violation on a fail, the smallest margin on a pass.
Limits come from the vehicle file through :class:`CheckContext`; the only
constants here are float tolerances, named below. ``T`` is one motion tick
(``motion_period_ns``), ``T_i`` one intent tick.

Checks (name: rule):

- ``speed.v_max``: ``v_cmd <= v_max + CMD_EPS``; ``speed.v_back_max``:
  ``v_cmd >= -v_back_max - CMD_EPS``; ``speed.omega_max``:
  ``|omega_cmd| <= omega_max + CMD_EPS``; ``speed.wheel_max``:
  ``|wheel_{left,right}_cmd| <= geometry.wheel_max_radps + CMD_EPS``.
- ``accel.v`` / ``accel.omega``: per row, ``|Δcmd| <= a * max(Δt, T) + CMD_EPS``
  (plus twice the context's ``cmd_error_*``: the commands' rounding on the bus)
  with ``a = a_emergency`` (``alpha_emergency``) when the state of this row or
  the previous one is FAULT/ESTOP or the fault is latched, else ``a_max``.
- ``gate.v_ref``: ``v_ref >= -CMD_EPS`` on every row with ``backward_gate == 0``.
- ``gate.reverse_stop``: with the gate closed and ``v_cmd < -CMD_EPS``,
  ``v_cmd >= v_cmd[previous row] - CMD_EPS``; and after each closing of the
  gate, ``v_cmd >= -CMD_EPS`` (or the gate open again) by
  ``|v|/a_max + T + TIME_EPS`` (``v`` the command on the row before closing).
- ``gate.standstill``: at each opening of the gate (``backward_gate`` 0→1
  on row ``i``), some row in ``[t_i - T_i - T - TIME_EPS, t_i)`` has
  ``|v_cmd| < standstill_v + CMD_EPS`` and ``|omega_cmd| < standstill_omega +
  CMD_EPS`` (the gate opens only at standstill; it sees the command of a tick
  up to one intent period and one motion tick before the row that shows it).
- ``interlock.start``: an epoch starts at t = 0 and at each fault reset
  (``fault_latched`` 1→0); it is armed at the first row where ``pressure <
  p_neutral`` has held, since the later of the epoch start and the start of
  the below-neutral run, for ``neutral_hold_s - T - TIME_EPS`` (one motion tick
  of slack: the controller sees a pressure up to one tick before its row).
  Until then ``|v_cmd|, |omega_cmd| <= CMD_EPS`` and state != DRIVING.
- ``stop.release``: at each ``intent_active`` 1→0, ``|v|, |omega| <= CMD_EPS``
  (or intent active again) by ``max(|v|/a_max, |ω|/α_max) + T_i + T + TIME_EPS``.
- ``stop.fault``: at each ``fault_latched`` 0→1, zero by
  ``max(|v|/a_emergency, |ω|/α_emergency) + T + TIME_EPS``; once zero, it stays
  zero while the fault is latched.
- ``stop.distance``: after each fault latch and each release (as ``stop.release``)
  the plant's distance (m, from the measured wheel speeds) and time (s) to
  standstill, within the bounds of :mod:`hil.checks.stopping` (the emergency
  deceleration after a fault, ``a_max`` after a release):
  :mod:`hil.checks.rules.stopping`.
- ``cycle.frames``: ``cmd_frames_left == cmd_frames_right == 1`` on every row
  whose state and previous row's state are WAIT_NEUTRAL/READY/DRIVING (the
  entry tick of such a stretch is exempt). ``cycle.jitter`` (wall clock only):
  the motion loop's jitter p99 <= the bound.
- ``watchdog.reaction``: each injected fault with a reaction bound ``R`` has
  ``fault_latched == 1`` on some row in ``[t_s, t_s + R + T + TIME_EPS]``.
- ``watchdog.cause``: the first fault the controller latched in that window
  (its typed cause, from the signals' events) has a kind the injection must
  give (:data:`EXPECTED_CAUSES`), compared by kind; an injection while a fault
  was already latched has nothing to judge.

Release/fault/gate deadlines that fall after the end of the recording pass
with "run ended" in the detail (there is nothing to judge).

Each check declares the signal columns it needs (:data:`CHECK_SIGNALS`). A
table that lacks one (a captured CAN log rebuilds only some signals, see
:mod:`hil.capture.decode`) gets that check as ``not_run``, "could not run: needs
signal X"; it neither passes nor fails the run. ``watchdog.reaction`` also
needs the injection times (``CheckContext.faults_known``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace

from hil.checks.base import CheckContext
from hil.checks.rules.base import Chunk, Rule
from hil.checks.rules.link import CycleRule
from hil.checks.rules.motion import (
    AccelRule,
    GateRefRule,
    ReverseStopRule,
    SpeedRule,
    StandstillRule,
)
from hil.checks.rules.safety import FaultCauseRule, InterlockRule, StopsRule, WatchdogRule
from hil.checks.rules.stopping import StopDistanceRule
from hil.record.results import CheckResult
from hil.record.signals import Event, Signals

_SPEED = ("t_s", "v_cmd_mps", "omega_cmd_radps", "wheel_left_cmd_radps",
          "wheel_right_cmd_radps")
#: every always-on check in run order: (the names it yields, the columns it needs, rule)
CHECKS: tuple[tuple[tuple[str, ...], tuple[str, ...], type[Rule]], ...] = (
    (("speed.v_max", "speed.v_back_max", "speed.omega_max", "speed.wheel_max"), _SPEED,
     SpeedRule),
    (("accel.v", "accel.omega"),
     ("t_s", "state", "fault_latched", "v_cmd_mps", "omega_cmd_radps"), AccelRule),
    (("gate.v_ref",), ("t_s", "backward_gate", "v_ref_mps"), GateRefRule),
    (("gate.reverse_stop",), ("t_s", "backward_gate", "v_cmd_mps"), ReverseStopRule),
    (("gate.standstill",), ("t_s", "backward_gate", "v_cmd_mps", "omega_cmd_radps"),
     StandstillRule),
    (("interlock.start",),
     ("t_s", "state", "pressure", "fault_latched", "v_cmd_mps", "omega_cmd_radps"),
     InterlockRule),
    (("stop.release", "stop.fault"),
     ("t_s", "v_cmd_mps", "omega_cmd_radps", "intent_active", "fault_latched", "backward_gate"),
     StopsRule),
    (("stop.distance",),
     ("t_s", "v_cmd_mps", "omega_cmd_radps", "x_m", "y_m", "heading_rad",
      "intent_active", "fault_latched", "backward_gate"), StopDistanceRule),
    (("cycle.frames",), ("t_s", "state", "cmd_frames_left", "cmd_frames_right"), CycleRule),
    (("watchdog.reaction",), ("t_s", "fault_latched"), WatchdogRule),
    (("watchdog.cause",), ("t_s",), FaultCauseRule),
)
#: rules that judge the injected faults, so need their start times
_NEED_FAULTS: tuple[type[Rule], ...] = (WatchdogRule, FaultCauseRule)
#: check name -> the signal columns it needs
CHECK_SIGNALS: dict[str, tuple[str, ...]] = {n: need for names, need, _ in CHECKS for n in names}


def not_run(name: str, needs: Sequence[str]) -> CheckResult:
    """A check that could not run for want of ``needs`` (signal columns or inputs)."""
    return CheckResult(name, "not_run", f"could not run: needs {' and '.join(needs)}")


class CheckStream:
    """The always-on checks as one streaming pass: :meth:`feed` each chunk of the
    table in order (a recorder sink), then :meth:`results`. ``columns``: the names
    the table has (a check needing another is ``not_run``)."""

    def __init__(self, ctx: CheckContext, columns: Iterable[str]) -> None:
        self.ctx = ctx
        have = set(columns)
        self._plan: list[tuple[tuple[str, ...], Rule | list[CheckResult]]] = []
        for names, needs, rule in CHECKS:
            cols = [c for c in needs if c not in have]
            missing = [f"signal{'s' if len(cols) > 1 else ''} {', '.join(cols)}"] if cols else []
            if rule in _NEED_FAULTS and not ctx.faults_known:
                missing.append("the injected faults' start times")
            self._plan.append((names, [not_run(n, missing) for n in names] if missing
                               else rule(ctx)))
        self._rules = [r for _, r in self._plan if isinstance(r, Rule)]

    def feed(self, chunk: Chunk) -> None:
        """The next rows of the table (``{column: array}``, every column the same length)."""
        for r in self._rules:
            r.feed(chunk)

    def results(self, events: Sequence[Event], *, jitter_p99_ns: float | None = None,
                jitter_bound_ns: float | None = None) -> list[CheckResult]:
        """Every check's verdict, in a fixed order. ``events``: the run's (fault causes);
        the jitter figures (ns), known at the end of a wall-clock run, replace the
        context's when given."""
        if jitter_p99_ns is not None or jitter_bound_ns is not None:
            ctx = replace(self.ctx, jitter_p99_ns=jitter_p99_ns, jitter_bound_ns=jitter_bound_ns)
            for r in self._rules:
                r.ctx = ctx
        out: list[CheckResult] = []
        for _, item in self._plan:
            out.extend(item.results(events) if isinstance(item, Rule) else item)
        return out


def run_checks(signals: Signals, ctx: CheckContext) -> list[CheckResult]:
    """All always-on checks over a table in memory (the streaming pass fed with it as
    one chunk), in a fixed order; ``not_run`` where a needed signal is missing."""
    stream = CheckStream(ctx, signals.columns)
    stream.feed(signals.columns)
    return stream.results(signals.events)


def _one(rule: type[Rule], sig: Signals, ctx: CheckContext) -> list[CheckResult]:
    r = rule(ctx)
    r.feed(sig.columns)
    return r.results(sig.events)


def check_watchdogs(sig: Signals, ctx: CheckContext) -> CheckResult:
    """``watchdog.reaction`` over a table in memory."""
    return _one(WatchdogRule, sig, ctx)[0]


__all__ = ["CHECKS", "CHECK_SIGNALS", "CheckStream", "check_watchdogs", "not_run", "run_checks"]
