"""What every check shares: the result and context types, the tolerances, and the two
streaming reductions the checks are built from (docs/memory.md).

:class:`ArgMin` keeps numpy's ``argmin`` over a column fed in chunks (the first
NaN, else the first smallest value); :class:`Latency` judges "each start reaches
*done* within its allowance" over chunks with O(1) state per open start. Both give
exactly what the whole-column computation gives, whatever the chunk boundaries
(hypothesis properties in tests/hil/checks/test_memory_stream.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firmware_bridge.config import VehicleConfig
from hil.checks.stopping import StoppingParams
from hil.record.results import CheckResult, InjectedFault

#: tolerance on commands, in their own units (m/s, rad/s, wheel rad/s):
#: covers float rounding and the 9-digit CSV round trip, far below one
#: acceleration step (a_max * T = 3e-3 m/s on Qolo)
CMD_EPS = 1e-6
#: tolerance on times (s), for float rounding of t_s
TIME_EPS = 1e-6
NS_PER_S = 1_000_000_000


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
    #: the rows are a wall-clock loop's ticks: a stop's latency is timed on the motion
    #: ticks that ran (:class:`TickClock`), a lost tick left to ``cycle.jitter``. A
    #: wall-clock run's own rows (``realtime``) and the capture of one (``hil check-log
    #: --wall-clock``, which has no loop statistics to judge the jitter with)
    ticks_run_clock: bool = False
    jitter_p99_ns: float | None = None
    jitter_bound_ns: float | None = None
    #: whether ``faults`` lists every injected fault (False for a captured log)
    faults_known: bool = True
    #: how far (s) an observed time may be from the controller's own: 0 in process
    #: (the rows are the controller's ticks); in process mode (``hil run --dut
    #: process``) the bench config's ``observation.delivery_tolerance_s`` (frames
    #: stamped on receipt, samples delivered over a socket). Widens the time
    #: interval a change is judged over, never a limit.
    time_tolerance_s: float = 0.0
    #: how far an observed command may be from the controller's own (m/s and rad/s):
    #: 0 in process and for float commands on the bus; in process mode with drives
    #: commanded in integer units (CiA 402 RPDO target velocity, rpm or increments/s)
    #: half a unit at each wheel, and as v and ω (process mode sets it from the drive
    #: protocol's decoder). ``speed.*`` allow an observed command this far beyond a
    #: limit and ``accel.*`` a change between two rows twice this (the controller's
    #: own command is within the limit; no limit is changed).
    cmd_error_mps: float = 0.0
    cmd_error_radps: float = 0.0
    cmd_error_wheel_radps: float = 0.0
    #: what the stopping-distance bounds add to the vehicle file (``stop.distance``;
    #: the bench config's ``stopping:`` section)
    stopping: StoppingParams = field(default_factory=StoppingParams)
    #: instants (s of run time) at which the bench itself cut the program short other
    #: than by a ``dut_freeze`` fault: its SIGKILL (process mode's ``dut_kill_s``, when
    #: it was sent); a tick it cut between its two sends is counted, not judged
    #: (:func:`hil.checks.rules.link.bench_cut_windows`)
    bench_cuts_s: tuple[float, ...] = ()

    @classmethod
    def from_vehicle(
        cls,
        vehicle: VehicleConfig,
        faults: Sequence[InjectedFault | tuple[float, float | None, str, float | None]] = (),
        *,
        realtime: bool = False,
        ticks_run_clock: bool | None = None,
        jitter_p99_ns: float | None = None,
        jitter_bound_ns: float | None = None,
        time_tolerance_s: float = 0.0,
        stopping: StoppingParams | None = None,
        cmd_error: tuple[float, float, float] = (0.0, 0.0, 0.0),
        bench_cuts_s: Sequence[float] = (),
    ) -> CheckContext:
        """A context with p_neutral and periods taken from the vehicle file;
        ``cmd_error``: (v m/s, ω rad/s, wheel rad/s) of the ``cmd_error_*`` fields;
        ``ticks_run_clock``: None is ``realtime``'s value."""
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
            ticks_run_clock=realtime if ticks_run_clock is None else ticks_run_clock,
            jitter_p99_ns=jitter_p99_ns,
            jitter_bound_ns=jitter_bound_ns,
            time_tolerance_s=time_tolerance_s,
            stopping=StoppingParams() if stopping is None else stopping,
            cmd_error_mps=cmd_error[0],
            cmd_error_radps=cmd_error[1],
            cmd_error_wheel_radps=cmd_error[2],
            bench_cuts_s=tuple(bench_cuts_s),
        )


def fmt(x: float) -> str:
    """A number in a check's detail text."""
    return f"{x:.6g}"


class ArgMin:
    """numpy's ``argmin`` over values offered in order, chunk by chunk: the first NaN
    if there is one, else the first smallest value. Keeps the value and a payload
    (whatever the caller needs about that row)."""

    __slots__ = ("payload", "value")

    def __init__(self) -> None:
        self.value: float | None = None
        self.payload: Any = None

    @property
    def is_nan(self) -> bool:
        v = self.value
        return v is not None and math.isnan(v)

    def offer(self, values: np.ndarray, payload: Callable[[int], Any]) -> None:
        """Offer a block of values (in order); ``payload(i)`` describes element ``i``."""
        if values.size == 0 or self.is_nan:
            return
        i = int(np.argmin(values))
        v = float(values[i])
        if self.value is None or math.isnan(v) or v < self.value:
            self.value, self.payload = v, payload(i)


class TickClock:
    """The time a wall-clock run's motion loop actually ran (s), row by row.

    On a loaded host a motion tick can be lost: a tick that starts after the next
    deadline has passed makes the scheduler skip that deadline, so a row is missing
    from the tick grid. The controller's ramps step once per tick run, so a stop
    spanning a lost tick takes one period longer in wall time. That lost period is the
    host's timing failure, judged by ``cycle.jitter`` and the overrun checks; a stop is
    judged on the ticks that ran. ``ticks_run_time(t)`` is ``t`` less the periods lost
    up to each row. A row starts at or after its deadline and before the next one (else
    that one is skipped), so its deadline is ``floor(t / T)`` on the grid anchored at
    t = 0, in whole ns; the periods lost up to it are that index less the first row's,
    less the rows before it (never fewer than before: a skipped deadline stays
    skipped). Exactly ``t`` when no tick is lost (every simulated-time run). Fed in
    order, chunk by chunk.
    """

    __slots__ = ("_first", "_period_ns", "_rows", "lost_ticks")

    def __init__(self, period_ns: int) -> None:
        self._period_ns = int(period_ns)
        self._first: int | None = None  # the first row's deadline index
        self._rows = 0
        self.lost_ticks = 0

    def ticks_run_time(self, t: np.ndarray) -> np.ndarray:
        """The chunk's times with the lost periods taken out (s)."""
        if t.size == 0:
            return t
        index = np.floor_divide(np.round(t * NS_PER_S).astype(np.int64), self._period_ns)
        if self._first is None:
            self._first = int(index[0])
        lost = index - self._first - (self._rows + np.arange(t.size))
        lost = np.maximum.accumulate(np.maximum(lost, self.lost_ticks))
        self._rows += int(t.size)
        self.lost_ticks = int(lost[-1])
        return t - lost * (self._period_ns / NS_PER_S)


class Latency:
    """Each *start* row must reach a *done* row (at or after it) within its allowance.

    Fed in chunks: :meth:`feed` with the chunk's times, the starts' positions in it
    and their allowances (s), and the chunk's done mask. A start waits (a few floats)
    until the first done row at or after it; starts resolve in their order, so the
    first smallest margin is numpy's ``argmin`` of the whole-table form. At
    :meth:`result`, a start still waiting passes when the run ended before its
    deadline (nothing to judge), else fails "not done by the end". With ``clock``
    (:meth:`TickClock.ticks_run_time` of the same rows) a latency is measured on
    that clock; the start is still reported at its row's time.
    """

    def __init__(self, name: str, what: str) -> None:
        self.name, self.what = name, what
        self.n = 0
        # (t of the start, its clock time, allowance s)
        self._waiting: list[tuple[float, float, float]] = []
        self._best = ArgMin()  # payload: (t0, latency (inf: never done), allowance, done)
        self._t_end: float | None = None
        self._c_end: float | None = None

    def feed(self, t: np.ndarray, starts: np.ndarray, allow: np.ndarray,
             done: np.ndarray, clock: np.ndarray | None = None) -> None:
        """One chunk: times (s), start positions (ascending), allowances (s), done mask;
        ``clock``: the times latencies are measured on (s; default ``t``)."""
        c = t if clock is None else clock
        if t.size:
            self._t_end, self._c_end = float(t[-1]), float(c[-1])
        idx = np.flatnonzero(done)
        if self._waiting and idx.size:
            c_done = float(c[idx[0]])
            t0 = np.array([w[0] for w in self._waiting])
            c0 = np.array([w[1] for w in self._waiting])
            al = np.array([w[2] for w in self._waiting])
            self._resolve(t0, c0, al, np.full(t0.size, c_done))
            self._waiting = []
        if starts.size == 0:
            return
        self.n += int(starts.size)
        pos = np.searchsorted(idx, starts)
        ok = pos < idx.size
        t0, c0 = t[starts], c[starts]
        if ok.any():
            self._resolve(t0[ok], c0[ok], allow[ok], c[idx[pos[ok]]])
        self._waiting.extend(zip(t0[~ok].tolist(), c0[~ok].tolist(), allow[~ok].tolist(),
                                 strict=True))

    def add(self, t0: float, allow: float, t_done: float | None, t_end: float) -> None:
        """One start judged on its own (the whole table seen): at ``t0`` (s), its
        allowance (s), when it was done (None: never) and the table's last time (s)."""
        self.n += 1
        self._t_end = self._c_end = t_end
        if t_done is None:
            self._waiting.append((t0, t0, allow))
        else:
            self._resolve(np.array([t0]), np.array([t0]), np.array([allow]),
                          np.array([t_done]))

    def _resolve(self, t0: np.ndarray, c0: np.ndarray, allow: np.ndarray,
                 c_done: np.ndarray) -> None:
        margin = c0 + allow + TIME_EPS - c_done
        self._best.offer(margin, lambda i: (float(t0[i]), float(c_done[i] - c0[i]),
                                            float(allow[i]), True))

    def result(self) -> CheckResult:
        """The verdict over everything fed."""
        name, what = self.name, self.what
        if self.n == 0:
            return CheckResult(name, "pass", f"no {what} in the run")
        if self._waiting:
            t0 = np.array([w[0] for w in self._waiting])
            c0 = np.array([w[1] for w in self._waiting])
            al = np.array([w[2] for w in self._waiting])
            deadline = c0 + al + TIME_EPS
            assert self._c_end is not None
            ends = np.where(self._c_end <= deadline, np.inf, deadline - np.inf)
            self._best.offer(ends, lambda i: (float(t0[i]), np.inf, float(al[i]), False))
            self._waiting = []
        margin = self._best.value
        t_start, lat, bound, done = self._best.payload
        assert margin is not None
        if margin < 0:
            got = f"done after {fmt(lat)} s" if done else "not done by the end"
            msg = f"{what} at t = {fmt(t_start)} s: {got}, bound {fmt(bound)} s"
            return CheckResult(name, "fail", msg, t_start, lat if done else None, bound)
        if np.isinf(margin):
            msg = f"{self.n} {what}(s); each in time or the run ended first"
            return CheckResult(name, "pass", msg, t_start, None, bound)
        msg = (f"{self.n} {what}(s) in time; slowest {fmt(lat)} s of {fmt(bound)} s at "
               f"t = {fmt(t_start)} s")
        return CheckResult(name, "pass", msg, t_start, lat, bound)


def reaction_bound_s(kind: str, vehicle: VehicleConfig) -> float | None:
    """How soon (s) the controller must latch a fault after an injection starts.

    None for kinds that need not fault (a fraction of frames lost or corrupted).
    Each bound is the detection rule's own time plus the task periods that
    sample it: one intent period for sensor faults, two motion ticks for link
    faults (the frame in flight and the tick that sees its absence).
    """
    intent_s = 1.0 / vehicle.intent.rate_hz
    tick_s = 1.0 / vehicle.motion.rate_hz
    d, s = vehicle.drive, vehicle.safety
    bounds = {
        "sensor_nan": intent_s + tick_s,
        "sensor_out_of_range": intent_s + tick_s,
        "sensor_stale": s.stale_sample_s + 2 * intent_s + tick_s,
        "sensor_stuck": None if s.stuck_s is None else s.stuck_s + 2 * intent_s + tick_s,
        "drive_silent": d.feedback_timeout_s + 2 * tick_s,
        "drive_no_feedback": d.feedback_timeout_s + 2 * tick_s,
        "drive_error": d.heartbeat_period_s + 2 * tick_s,
        "can_send_failure": 2 * tick_s,
        # the frame is received by the next poll of the motion tick
        "rogue_sender": 2 * tick_s,
        # CiA 402: an EMCY is sent at once; a stopped heartbeat is missed after its timeout
        "drive_emcy": 2 * tick_s,
        "drive_heartbeat_stop": d.heartbeat_timeout_s + 2 * tick_s,
        # CiA 402 start-up faults act at the start-up, which begins at t = 0 (the
        # scenario refuses them at any other time): it fails by startup_timeout_s
        "drive_stays_disabled": d.startup_timeout_s + 2 * tick_s,
        "drive_sdo_abort": d.startup_timeout_s + 2 * tick_s,
        "drive_wrong_mode": d.startup_timeout_s + 2 * tick_s,
        # the drive's RPDO deadline (command_watchdog_s), then its EMCY 8250h
        "drive_rpdo_timeout": d.command_watchdog_s + 3 * tick_s,
        # the boot-up message says so at once: the drive is not running
        "drive_nmt_reset": 2 * tick_s,
    }
    return bounds.get(kind)


__all__ = [
    "CMD_EPS",
    "NS_PER_S",
    "TIME_EPS",
    "ArgMin",
    "CheckContext",
    "Latency",
    "fmt",
    "reaction_bound_s",
]
