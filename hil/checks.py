"""The always-on checks of every run (DESIGN.md sections 4 and 7), over a Signals table.

Every check is vectorised numpy over the per-motion-tick table
(:mod:`hil.signals`) and yields a :class:`CheckResult` with its evidence:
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
:mod:`hil.check_log`) gets that check as ``not_run``, "could not run: needs
signal X"; it neither passes nor fails the run. ``watchdog.reaction`` also
needs the injection times (``CheckContext.faults_known``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from firmware_bridge.config import VehicleConfig
from firmware_bridge.faults import FaultKind
from firmware_bridge.states import ControllerState as S
from hil.signals import Signals

Verdict = Literal["pass", "fail", "not_run"]

#: tolerance on commands, in their own units (m/s, rad/s, wheel rad/s):
#: covers float rounding and the 9-digit CSV round trip, far below one
#: acceleration step (a_max * T = 3e-3 m/s on Qolo)
CMD_EPS = 1e-6
#: tolerance on times (s), for float rounding of t_s
TIME_EPS = 1e-6
NS_PER_S = 1_000_000_000
#: jitter bound used in wall-clock mode when the context gives none: this fraction of T
DEFAULT_JITTER_FRACTION = 0.25

_CYCLE_STATES = (int(S.WAIT_NEUTRAL), int(S.READY), int(S.DRIVING))
_EMERGENCY_STATES = (int(S.FAULT), int(S.ESTOP))


@dataclass(frozen=True, slots=True)
class CheckResult:
    """One check's verdict with its evidence.

    ``t_s``, ``value`` and ``bound`` are the worst (or first) violation on a
    fail, and the point of smallest margin on a pass (``None`` when there is no
    such point, e.g. nothing to check); units are those of the checked signal.
    """

    name: str
    verdict: Verdict
    detail: str
    t_s: float | None = None
    value: float | None = None
    bound: float | None = None

    @property
    def passed(self) -> bool:
        return self.verdict == "pass"

    @property
    def failed(self) -> bool:
        """The check ran and failed (``not_run`` is neither passed nor failed)."""
        return self.verdict == "fail"


@dataclass(frozen=True, slots=True)
class InjectedFault:
    """A fault injected by the scenario: ``[t_s, until_s)`` s, and the reaction bound (s)."""

    t_s: float
    until_s: float | None
    kind: str
    reaction_s: float | None = None


@dataclass(frozen=True, slots=True)
class CheckContext:
    """What the always-on checks need besides the signals.

    ``p_neutral`` in calibrated pressure units; periods in ns; jitter in ns.
    """

    vehicle: VehicleConfig
    p_neutral: float
    motion_period_ns: int
    intent_period_ns: int
    faults: tuple[InjectedFault, ...] = ()
    realtime: bool = False
    jitter_p99_ns: float | None = None
    jitter_bound_ns: float | None = None
    #: whether ``faults`` lists every injected fault (False for a captured log)
    faults_known: bool = True
    #: how far (s) an observed time may be from the controller's own: 0 in process
    #: (the rows are the controller's ticks); in process mode (``hil run --dut
    #: process``) the vehicle file's ``observation.delivery_tolerance_s`` (frames
    #: stamped on receipt, samples delivered over a socket). Widens the time
    #: interval a change is judged over, never a limit.
    time_tolerance_s: float = 0.0

    @classmethod
    def from_vehicle(
        cls,
        vehicle: VehicleConfig,
        faults: Sequence[InjectedFault | tuple[float, float | None, str, float | None]] = (),
        *,
        realtime: bool = False,
        jitter_p99_ns: float | None = None,
        jitter_bound_ns: float | None = None,
        time_tolerance_s: float = 0.0,
    ) -> CheckContext:
        """A context with p_neutral and periods taken from the vehicle file."""
        fs = tuple(f if isinstance(f, InjectedFault) else InjectedFault(*f) for f in faults)
        return cls(
            vehicle=vehicle,
            # the input device's neutral: the torso bar's dead-zone pressure, or the
            # joystick's dead zone (its intent's "pressure" is the radial deflection)
            p_neutral=(vehicle.intent.p_neutral if vehicle.joystick is None
                       else vehicle.joystick.dead_zone),
            motion_period_ns=NS_PER_S // vehicle.motion.rate_hz,
            intent_period_ns=NS_PER_S // vehicle.intent.rate_hz,
            faults=fs,
            realtime=realtime,
            jitter_p99_ns=jitter_p99_ns,
            jitter_bound_ns=jitter_bound_ns,
            time_tolerance_s=time_tolerance_s,
        )


def _f(x: float) -> str:
    return f"{x:.6g}"


def _state_in(st: np.ndarray, states: tuple[int, ...]) -> np.ndarray:
    out = st == states[0]
    for s in states[1:]:
        out |= st == s
    return out


def _col(sig: Signals, name: str) -> np.ndarray:
    return np.asarray(sig.columns[name], dtype=np.float64)


def _upper(name: str, t: np.ndarray, x: np.ndarray, bound: float, what: str) -> CheckResult:
    """``x <= bound + CMD_EPS`` everywhere (NaN fails)."""
    if x.size == 0:
        return CheckResult(name, "pass", "no rows")
    margin = bound - x
    i = int(np.argmin(margin))  # argmin returns the first NaN if there is one
    if not margin[i] >= -CMD_EPS:
        n = int(np.count_nonzero(~(margin >= -CMD_EPS)))
        msg = f"{what} = {_f(x[i])} exceeds {_f(bound)} at t = {_f(t[i])} s ({n} rows)"
        return CheckResult(name, "fail", msg, float(t[i]), float(x[i]), bound)
    msg = f"{what} <= {_f(bound)}; worst margin {_f(margin[i])} at t = {_f(t[i])} s"
    return CheckResult(name, "pass", msg, float(t[i]), float(x[i]), bound)


def check_speed(sig: Signals, ctx: CheckContext) -> list[CheckResult]:
    """Speed limits (m/s, rad/s, wheel rad/s)."""
    lim, t = ctx.vehicle.limits, _col(sig, "t_s")
    v, w = _col(sig, "v_cmd_mps"), _col(sig, "omega_cmd_radps")
    wl, wr = _col(sig, "wheel_left_cmd_radps"), _col(sig, "wheel_right_cmd_radps")
    wheel = np.maximum(np.abs(wl), np.abs(wr))  # np.maximum propagates NaN
    back = _upper("speed.v_back_max", t, -v, lim.v_back_max_mps, "-v_cmd")
    if back.value is not None:  # report the signed command and bound
        back = CheckResult(
            back.name, back.verdict, back.detail, back.t_s, -back.value, -lim.v_back_max_mps
        )
    return [
        _upper("speed.v_max", t, v, lim.v_max_mps, "v_cmd"),
        back,
        _upper("speed.omega_max", t, np.abs(w), lim.omega_max_radps, "|omega_cmd|"),
        _upper("speed.wheel_max", t, wheel, ctx.vehicle.geometry.wheel_max_radps, "|wheel cmd|"),
    ]


def check_accel(sig: Signals, ctx: CheckContext) -> list[CheckResult]:
    """Acceleration limits per tick (m/s², rad/s²)."""
    lim, t = ctx.vehicle.limits, _col(sig, "t_s")
    if len(t) < 2:
        return [
            CheckResult("accel.v", "pass", "fewer than 2 rows"),
            CheckResult("accel.omega", "pass", "fewer than 2 rows"),
        ]
    st = _col(sig, "state")
    emerg = _state_in(st, _EMERGENCY_STATES) | (_col(sig, "fault_latched") > 0.5)
    emerg = emerg[1:] | emerg[:-1]
    dt = np.maximum(np.diff(t), ctx.motion_period_ns / NS_PER_S)
    out = []
    for name, col, a_n, a_e in (
        ("accel.v", "v_cmd_mps", lim.a_max_mps2, lim.a_emergency_mps2),
        ("accel.omega", "omega_cmd_radps", lim.alpha_max_radps2, lim.alpha_emergency_radps2),
    ):
        d = np.abs(np.diff(_col(sig, col)))
        a = np.where(emerg, a_e, a_n)
        margin = a * dt + CMD_EPS - d
        i = int(np.argmin(margin))  # the first NaN if there is one
        acc, bound, ti = float(d[i] / dt[i]), float(a[i]), float(t[i + 1])
        if not margin[i] >= 0:
            n = int(np.count_nonzero(~(margin >= 0)))
            msg = f"|d{col}/dt| = {_f(acc)} exceeds {_f(bound)} at t = {_f(ti)} s ({n} ticks)"
            out.append(CheckResult(name, "fail", msg, ti, acc, bound))
        else:
            msg = f"|d{col}/dt| within limits; closest {_f(acc)} of {_f(bound)} at t = {_f(ti)} s"
            out.append(CheckResult(name, "pass", msg, ti, acc, bound))
    return out


def _first_done(done: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """For each start index, the first index >= it where ``done``; -1 if none."""
    idx = np.flatnonzero(done)
    pos = np.searchsorted(idx, starts)
    ok = pos < idx.size
    out = np.full(starts.shape, -1, dtype=np.int64)
    out[ok] = idx[pos[ok]]
    return out


def _latency(
    name: str, t: np.ndarray, starts: np.ndarray, done: np.ndarray, allow: np.ndarray, what: str
) -> CheckResult:
    """Each start must reach ``done`` within ``allow`` s (per start) after ``t[start]``."""
    if starts.size == 0:
        return CheckResult(name, "pass", f"no {what} in the run")
    k = _first_done(done, starts)
    deadline = t[starts] + allow + TIME_EPS
    t_done = np.where(k >= 0, t[np.maximum(k, 0)], np.inf)
    ended = (k < 0) & (t[-1] <= deadline)
    margin = np.where(ended, np.inf, deadline - t_done)
    i = int(np.argmin(margin))
    t0, lat, bound = float(t[starts[i]]), float(t_done[i] - t[starts[i]]), float(allow[i])
    if margin[i] < 0:
        got = "not done by the end" if k[i] < 0 else f"done after {_f(lat)} s"
        msg = f"{what} at t = {_f(t0)} s: {got}, bound {_f(bound)} s"
        return CheckResult(name, "fail", msg, t0, lat if k[i] >= 0 else None, bound)
    if np.isinf(margin[i]):
        msg = f"{starts.size} {what}(s); each in time or the run ended first"
        return CheckResult(name, "pass", msg, t0, None, bound)
    msg = f"{starts.size} {what}(s) in time; slowest {_f(lat)} s of {_f(bound)} s at t = {_f(t0)} s"
    return CheckResult(name, "pass", msg, t0, lat, bound)


def _rises(x: np.ndarray) -> np.ndarray:
    """Indices where a 0/1 column goes 0→1."""
    b = x > 0.5
    return np.flatnonzero(b[1:] & ~b[:-1]) + 1


def _falls(x: np.ndarray) -> np.ndarray:
    """Indices where a 0/1 column goes 1→0."""
    return _rises(1.0 - x)


def _prev(x: np.ndarray, i: np.ndarray) -> np.ndarray:
    return x[np.maximum(i - 1, 0)]


def _zero(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    return (np.abs(v) <= CMD_EPS) & (np.abs(w) <= CMD_EPS)


def check_gate(sig: Signals, ctx: CheckContext) -> list[CheckResult]:
    """No reverse while the backward gate is closed (m/s): gate.v_ref, gate.reverse_stop."""
    return [check_gate_ref(sig, ctx), check_reverse_stop(sig, ctx)]


def check_gate_ref(sig: Signals, ctx: CheckContext) -> CheckResult:
    """``gate.v_ref``: no negative intent (m/s) while the backward gate is closed."""
    t, closed = _col(sig, "t_s"), _col(sig, "backward_gate") < 0.5
    v_ref = _col(sig, "v_ref_mps")
    ref = _upper("gate.v_ref", t[closed], -v_ref[closed], 0.0, "-v_ref (gate closed)")
    if ref.value is not None:
        ref = CheckResult(ref.name, ref.verdict, ref.detail, ref.t_s, -ref.value, 0.0)
    return ref


def check_reverse_stop(sig: Signals, ctx: CheckContext) -> CheckResult:
    """``gate.reverse_stop``: reverse (m/s) only decays once the gate closes, and stops in time."""
    t, closed = _col(sig, "t_s"), _col(sig, "backward_gate") < 0.5
    v = _col(sig, "v_cmd_mps")
    # never more negative while closed and reversing
    v_prev = np.concatenate((v[:1], v[:-1]))
    worse = closed & (v < -CMD_EPS) & (v < v_prev - CMD_EPS)
    if worse.any():
        i = int(np.flatnonzero(worse)[0])
        msg = (
            f"gate closed, v_cmd went from {_f(v[i - 1])} to {_f(v[i])} m/s at t = "
            f"{_f(t[i])} s (more negative; {int(worse.sum())} ticks)"
        )
        return CheckResult(
            "gate.reverse_stop", "fail", msg, float(t[i]), float(v[i]), float(v[i - 1])
        )
    starts = np.flatnonzero(closed & ~np.concatenate(([False], closed[:-1])))
    starts = starts[_prev(v, starts) < -CMD_EPS]
    allow = (
        np.abs(_prev(v, starts)) / ctx.vehicle.limits.a_max_mps2 + ctx.motion_period_ns / NS_PER_S
    )
    stop = _latency(
        "gate.reverse_stop",
        t,
        starts,
        (v >= -CMD_EPS) | ~closed,
        allow,
        "gate closing while reversing",
    )
    return stop


def check_gate_standstill(sig: Signals, ctx: CheckContext) -> CheckResult:
    """The backward gate opens only at standstill (m/s, rad/s)."""
    name, t = "gate.standstill", _col(sig, "t_s")
    opens = _rises(_col(sig, "backward_gate"))
    if opens.size == 0:
        return CheckResult(name, "pass", "the gate never opened")
    s = ctx.vehicle.safety
    v, w = np.abs(_col(sig, "v_cmd_mps")), np.abs(_col(sig, "omega_cmd_radps"))
    still = (v < s.standstill_v_mps + CMD_EPS) & (w < s.standstill_omega_radps + CMD_EPS)
    look_s = (ctx.intent_period_ns + ctx.motion_period_ns) / NS_PER_S + TIME_EPS
    firsts = np.searchsorted(t, t[opens] - look_s)
    for i, lo in zip(opens, firsts, strict=True):
        if not still[lo:i].any():
            k = lo + int(np.argmin(v[lo:i])) if i > lo else i
            msg = (f"gate opened at t = {_f(t[i])} s with v_cmd = {_f(v[k])} m/s, omega_cmd = "
                   f"{_f(w[k])} rad/s (standstill: below {_f(s.standstill_v_mps)} m/s, "
                   f"{_f(s.standstill_omega_radps)} rad/s)")
            return CheckResult(name, "fail", msg, float(t[i]), float(v[k]), s.standstill_v_mps)
    return CheckResult(name, "pass", f"the gate opened {opens.size} time(s), each at standstill",
                       float(t[opens[0]]), None, s.standstill_v_mps)


def _region(n: int, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Boolean mask of the union of ``[starts[k], ends[k])`` row ranges."""
    d = np.zeros(n + 1, dtype=np.int64)
    np.add.at(d, starts, 1)
    np.add.at(d, ends, -1)
    return np.cumsum(d[:-1]) > 0


def check_interlock(sig: Signals, ctx: CheckContext) -> CheckResult:
    """Start interlock: no motion until neutral has been held (s) after t = 0 and each reset."""
    name, t, n = "interlock.start", _col(sig, "t_s"), len(sig)
    if n == 0:
        return CheckResult(name, "pass", "no rows")
    v, w, st = _col(sig, "v_cmd_mps"), _col(sig, "omega_cmd_radps"), _col(sig, "state")
    below = _col(sig, "pressure") < ctx.p_neutral
    idx = np.arange(n)
    run_start = np.maximum.accumulate(
        np.where(below & ~np.concatenate(([False], below[:-1])), idx, 0)
    )
    epochs = np.concatenate(([0], _falls(_col(sig, "fault_latched"))))
    is_epoch = np.zeros(n, dtype=bool)
    is_epoch[epochs] = True
    epoch_of = np.maximum.accumulate(np.where(is_epoch, idx, 0))
    held = t - np.maximum(t[run_start], t[epoch_of])
    hold = ctx.vehicle.safety.neutral_hold_s - ctx.motion_period_ns / NS_PER_S - TIME_EPS
    armed = below & (held >= hold)
    arm = _first_done(armed, epochs)
    nxt = np.concatenate((epochs[1:], [n]))
    ends = np.where((arm >= 0) & (arm < nxt), arm, nxt)
    region = _region(n, epochs, ends)
    moving = ~_zero(v, w) | (st == int(S.DRIVING))
    bad = region & moving
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        mag = float(max(abs(v[i]), abs(w[i])))
        msg = (
            f"before neutral was held {_f(ctx.vehicle.safety.neutral_hold_s)} s: state "
            f"{S(int(st[i])).name}, v_cmd = {_f(v[i])}, omega_cmd = {_f(w[i])} at t = "
            f"{_f(t[i])} s ({int(bad.sum())} rows)"
        )
        return CheckResult(name, "fail", msg, float(t[i]), mag, 0.0)
    armed_at = [f"{_f(t[a])} s" for a in arm if a >= 0]
    msg = (
        f"{epochs.size} interlock epoch(s) with zero command until armed "
        f"(armed at {', '.join(armed_at) or 'never'})"
    )
    return CheckResult(name, "pass", msg, float(t[arm[0]]) if arm[0] >= 0 else None, 0.0, 0.0)


def check_stops(sig: Signals, ctx: CheckContext) -> list[CheckResult]:
    """Stop latency after release (a_max) and after a fault (a_emergency), in s."""
    lim, t = ctx.vehicle.limits, _col(sig, "t_s")
    v, w = _col(sig, "v_cmd_mps"), _col(sig, "omega_cmd_radps")
    zero, T = _zero(v, w), ctx.motion_period_ns / NS_PER_S
    active, latched = _col(sig, "intent_active"), _col(sig, "fault_latched")
    rel = _falls(active)
    # A body release while the backward gate is open is not a release of the
    # command: with both thumbs the thumbs hold reverse (DESIGN.md §2), and the
    # gate's closing is checked by gate.reverse_stop.
    rel = rel[_col(sig, "backward_gate")[rel] < 0.5]
    v0, w0 = np.abs(_prev(v, rel)), np.abs(_prev(w, rel))
    allow = np.maximum(v0 / lim.a_max_mps2, w0 / lim.alpha_max_radps2)
    # both ends of a latency are observed times: each may be off by the tolerance
    tol2 = 2.0 * ctx.time_tolerance_s
    allow = allow + ctx.intent_period_ns / NS_PER_S + T + tol2
    release = _latency("stop.release", t, rel, zero | (active > 0.5), allow, "release")
    flt = _rises(latched)
    if latched.size and latched[0] > 0.5:
        flt = np.concatenate(([0], flt))
    v0, w0 = np.abs(_prev(v, flt)), np.abs(_prev(w, flt))
    allow = np.maximum(v0 / lim.a_emergency_mps2, w0 / lim.alpha_emergency_radps2) + T + tol2
    fault = _latency("stop.fault", t, flt, zero, allow, "fault latch")
    if fault.passed and flt.size:
        resets = np.concatenate((_falls(latched), [t.size]))  # sentinel: latched to the end
        ends = resets[np.searchsorted(resets, flt)]
        k = _first_done(zero, flt)
        k = np.where((k >= 0) & (k < ends), k, ends)
        bad = _region(t.size, k, ends) & ~zero
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            mag = float(max(abs(v[i]), abs(w[i])))
            msg = f"command moved again while the fault was latched: {_f(mag)} at t = {_f(t[i])} s"
            fault = CheckResult("stop.fault", "fail", msg, float(t[i]), mag, 0.0)
    return [release, fault]


def check_cycle(sig: Signals, ctx: CheckContext) -> list[CheckResult]:
    """One Set_Input_Vel per drive per motion tick; jitter (ns) in wall-clock mode."""
    t, st = _col(sig, "t_s"), _col(sig, "state")
    fl, fr = _col(sig, "cmd_frames_left"), _col(sig, "cmd_frames_right")
    live = _state_in(st, _CYCLE_STATES)
    live[1:] &= live[:-1]
    if live.size:
        live[0] = False
    bad = live & ((fl != 1) | (fr != 1))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        side, got = ("left", fl[i]) if fl[i] != 1 else ("right", fr[i])
        msg = (
            f"{_f(got)} Set_Input_Vel frames to the {side} drive in the tick at t = "
            f"{_f(t[i])} s (state {S(int(st[i])).name}; {int(bad.sum())} bad ticks)"
        )
        out = [CheckResult("cycle.frames", "fail", msg, float(t[i]), float(got), 1.0)]
    else:
        out = [
            CheckResult(
                "cycle.frames",
                "pass",
                f"exactly one command per drive in each of {int(live.sum())} ticks",
                None,
                1.0,
                1.0,
            )
        ]
    if ctx.realtime:
        bound = ctx.jitter_bound_ns
        if bound is None:
            bound = DEFAULT_JITTER_FRACTION * ctx.motion_period_ns
        j = ctx.jitter_p99_ns
        if j is None:
            out.append(
                CheckResult(
                    "cycle.jitter", "fail", "no loop statistics recorded", None, None, bound
                )
            )
        else:
            ok = j <= bound
            msg = f"motion loop jitter p99 {_f(j)} ns {'<=' if ok else '>'} {_f(bound)} ns"
            out.append(CheckResult("cycle.jitter", "pass" if ok else "fail", msg, None, j, bound))
    return out


def check_watchdogs(sig: Signals, ctx: CheckContext) -> CheckResult:
    """Each injected fault with a reaction bound latches a fault in time (s)."""
    name, t, latched = "watchdog.reaction", _col(sig, "t_s"), _col(sig, "fault_latched") > 0.5
    faults = [f for f in ctx.faults if f.reaction_s is not None]
    if not faults or t.size == 0:
        return CheckResult(name, "pass", "no injected fault with a reaction bound")
    t_f = np.array([f.t_s for f in faults], dtype=np.float64)
    starts = np.searchsorted(t, t_f)
    ok = starts < t.size  # a fault injected after the last row has nothing to judge
    starts, t_f = starts[ok], t_f[ok]
    react = np.array([f.reaction_s for f in faults], dtype=np.float64)[ok]
    # _latency measures from the first row at or after the injection
    allow = t_f + react + ctx.motion_period_ns / NS_PER_S + ctx.time_tolerance_s - t[starts]
    r = _latency(name, t, starts, latched, allow, "injected fault")
    kinds = ", ".join(sorted({f.kind for f in faults}))
    return CheckResult(r.name, r.verdict, f"{r.detail} [{kinds}]", r.t_s, r.value, r.bound)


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
    # CiA 402: an EMCY marks the drive faulted (the watchdog's drive error)
    "drive_emcy": frozenset({K.DRIVE_ERROR, K.DRIVE_EMERGENCY}),
    "drive_heartbeat_stop": frozenset({K.DRIVE_HEARTBEAT_MISSING}),
    "drive_stays_disabled": frozenset({K.DRIVE_STARTUP_FAILED}),
    "drive_sdo_abort": frozenset({K.DRIVE_STARTUP_FAILED}),
}


def check_fault_causes(sig: Signals, ctx: CheckContext) -> CheckResult:
    """Each injected fault with a reaction bound latched a fault of its kind."""
    name = "watchdog.cause"
    faults = [f for f in ctx.faults if f.reaction_s is not None and f.kind in EXPECTED_CAUSES]
    latched = [(e.t_s, e.fault) for e in sig.events if e.fault is not None]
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


_SPEED = ("t_s", "v_cmd_mps", "omega_cmd_radps", "wheel_left_cmd_radps",
          "wheel_right_cmd_radps")
_CheckFn = Callable[[Signals, CheckContext], "CheckResult | list[CheckResult]"]
#: every always-on check in run order: (the names it yields, the columns it needs, function)
CHECKS: tuple[tuple[tuple[str, ...], tuple[str, ...], _CheckFn], ...] = (
    (("speed.v_max", "speed.v_back_max", "speed.omega_max", "speed.wheel_max"), _SPEED,
     check_speed),
    (("accel.v", "accel.omega"),
     ("t_s", "state", "fault_latched", "v_cmd_mps", "omega_cmd_radps"), check_accel),
    (("gate.v_ref",), ("t_s", "backward_gate", "v_ref_mps"), check_gate_ref),
    (("gate.reverse_stop",), ("t_s", "backward_gate", "v_cmd_mps"), check_reverse_stop),
    (("gate.standstill",), ("t_s", "backward_gate", "v_cmd_mps", "omega_cmd_radps"),
     check_gate_standstill),
    (("interlock.start",),
     ("t_s", "state", "pressure", "fault_latched", "v_cmd_mps", "omega_cmd_radps"),
     check_interlock),
    (("stop.release", "stop.fault"),
     ("t_s", "v_cmd_mps", "omega_cmd_radps", "intent_active", "fault_latched", "backward_gate"),
     check_stops),
    (("cycle.frames",), ("t_s", "state", "cmd_frames_left", "cmd_frames_right"), check_cycle),
    (("watchdog.reaction",), ("t_s", "fault_latched"), check_watchdogs),
    (("watchdog.cause",), ("t_s",), check_fault_causes),
)
#: checks that judge the injected faults, so need their start times
_NEED_FAULTS: tuple[_CheckFn, ...] = (check_watchdogs, check_fault_causes)
#: check name -> the signal columns it needs
CHECK_SIGNALS: dict[str, tuple[str, ...]] = {n: need for names, need, _ in CHECKS for n in names}


def not_run(name: str, needs: Sequence[str]) -> CheckResult:
    """A check that could not run for want of ``needs`` (signal columns or inputs)."""
    return CheckResult(name, "not_run", f"could not run: needs {' and '.join(needs)}")


def run_checks(signals: Signals, ctx: CheckContext) -> list[CheckResult]:
    """All always-on checks, in a fixed order; ``not_run`` where a needed signal is missing."""
    out: list[CheckResult] = []
    for names, needs, fn in CHECKS:
        cols = [c for c in needs if c not in signals.columns]
        missing = [f"signal{'s' if len(cols) > 1 else ''} {', '.join(cols)}"] if cols else []
        if fn in _NEED_FAULTS and not ctx.faults_known:
            missing.append("the injected faults' start times")
        if missing:
            out.extend(not_run(n, missing) for n in names)
            continue
        res = fn(signals, ctx)
        out.extend(res if isinstance(res, list) else [res])
    return out
