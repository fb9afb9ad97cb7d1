"""``cycle.jitter`` judged from the bus: the controller's motion period in process mode.

In process mode (``hil run --dut process``, ``hil bench --dut process``) the bench has no
loop statistics of the program; it sees each motion tick when the tick's first
velocity command frame is received (kernel receive stamps). The program's scheduler runs
tick k at its deadline ``phase + k * T`` exactly (never early; a tick that starts past its
next deadline skips the passed ones, :mod:`firmware_bridge.scheduler`); the frame is
received after the tick's start jitter, the computation before the send and the delivery.
So, over the rows with command frames:

1. the grid: the ticks' phases mod T, centred on the densest phase; the lower envelope
   of the phases within T/4 of it (:data:`ENVELOPE_PERCENTILE` per :data:`WINDOW_S`
   window, interpolated: the program's clock and the receive stamps may drift apart by
   some ppm) is a tick seen with no delay;
2. each tick's lateness behind that envelope, in [-``EARLY_NS``, T - ``EARLY_NS``) (a tick
   a period late is a skipped one);
3. ``cycle.jitter`` passes when the lateness p99 <= ``jitter_bound_ns`` +
   ``observation.send_spread_ns`` (the bench config's bound and its spread of
   computation and delivery)
   and the median period between consecutive ticks is T within that bound (a loop at
   the wrong rate fails);
4. a run whose controller was never in a state that commands the drives (WAIT_NEUTRAL,
   READY, DRIVING: its drives did not come up, and a CiA 402 master sends no PDO to a
   drive it did not start) has no tick to judge: ``not_run``, as ``cycle.frames`` judges
   no tick there;
5. ticks not seen (a skipped deadline, or a lost frame) are counted in the detail, not
   judged: there is no bound for them. The program's own figures from its
   log (``controller.log`` summary: jitter p99, overruns) are quoted beside.

``cycle.send_spread`` (:func:`send_spread_check`): the program sends a tick's two
commands back to back, so the second must reach the bus within half a motion
period plus the delivery tolerance of the first (the observer's tick gap,
:func:`hil.dut.process.table.tick_gap_s`). One later than that was sent late: the
program was stalled between the two sends, and for that long one wheel had its new
command and the other its old one. The observer keeps such a command in its tick
(:class:`~hil.dut.bus_observer.BusObserver`), so ``cycle.frames`` counts it as sent;
this check fails on it, naming the tick and the spread. Every tick of WAIT_NEUTRAL,
READY or DRIVING with a command is judged, but the ticks the bench cut (a
``dut_freeze``'s SIGSTOP and SIGCONT, a ``dut_kill_s``'s SIGKILL:
:func:`hil.checks.rules.link.bench_cut_windows`), which are counted in the detail.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from firmware_bridge.config import VehicleConfig
from firmware_bridge.rt import describe_realtime
from hil.checks.bench import BenchParams
from hil.checks.rules.base import CYCLE_STATES, state_in
from hil.checks.rules.link import CUT_TEXT
from hil.record.results import CheckResult
from hil.record.signals import Signals

NS_PER_S = 1_000_000_000
#: phase-envelope window (s) and its percentile: the least-delayed ticks of each window
WINDOW_S = 0.5
ENVELOPE_PERCENTILE = 1.0
#: a tick may be seen this far (ns) before the envelope (it is a percentile, not the minimum)
EARLY_NS = 200_000
#: consecutive command ticks further apart than this many periods: the controller was not
#: commanding in between (drives IDLE after a fault's stop), not skipped ticks
MAX_GAP_TICKS = 50
#: bins of the phase histogram that finds the densest phase
PHASE_BINS = 40


def program_log_record(log_path: Path, event: str, step: str | None = None,
                       ) -> dict[str, Any] | None:
    """The last record of the program's JSON log whose ``event`` (and ``step``, when
    given) match, or None (no such line, or no log)."""
    found = None
    try:
        lines = log_path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return None
    for line in lines:
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if isinstance(rec, dict) and rec.get("event") == event and (
                step is None or rec.get("step") == step):
            found = rec
    return found


def program_summary(log_path: Path) -> dict[str, Any] | None:
    """The program's own loop summary (its JSON log's ``summary`` line), or None."""
    return program_log_record(log_path, "summary")


def program_realtime(log_path: Path) -> str:
    """What the program's real-time set-up got, as its log's start-up line says it
    (``sched_fifo=priority 30; ...``), or why that is not known."""
    rec = program_log_record(log_path, "startup", "realtime")
    if rec is None:
        return "not known (no real-time line in the program's log)"
    keys = ("sched_fifo", "affinity", "threads", "mlockall")   # the program's, in its order
    return describe_realtime({k: str(rec[k]) for k in keys if k in rec})


def tick_lateness_ns(t_s: np.ndarray, period_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(lateness ns behind the grid's envelope, grid index) of each tick time (s, sorted)."""
    T = period_ns / NS_PER_S
    t = np.asarray(t_s, dtype=np.float64)
    phase = np.mod(t, T)
    hist, edges = np.histogram(phase, bins=PHASE_BINS, range=(0.0, T))
    c = 0.5 * (edges[int(np.argmax(hist))] + edges[int(np.argmax(hist)) + 1])
    d = np.mod(phase - c + T / 2, T) - T / 2
    w = np.floor((t - t[0]) / WINDOW_S).astype(np.int64)
    ids = np.unique(w)
    centres = np.array([t[w == i].mean() for i in ids])
    # the envelope from the ticks near the densest phase: a tick later than T/2 wraps to
    # a phase before it and must not become the envelope
    near = np.abs(d) < T / 4
    base = np.array([np.percentile(d[(w == i) & near] if ((w == i) & near).any() else d[w == i],
                                   ENVELOPE_PERCENTILE) for i in ids])
    env = np.interp(t, centres, base)
    early = EARLY_NS / NS_PER_S
    late = np.mod(d - env + early, T) - early
    k = np.rint((t - c - env - late) / T).astype(np.int64)
    return late * NS_PER_S, k


def observed_cycle_check(signals: Signals, vehicle: VehicleConfig,
                         log_path: Path | None = None,
                         params: BenchParams | None = None) -> CheckResult:
    """``cycle.jitter`` from the command frames' receive times (see the module
    docstring); ``params``: the bench config (None: its defaults)."""
    name = "cycle.jitter"
    m = vehicle.motion
    params = params or BenchParams()
    period_ns = NS_PER_S // m.rate_hz
    spread = params.observation.send_spread_ns
    bound = float(params.jitter_bound_ns + spread)
    c = signals.columns
    t = c["t_s"][(c["cmd_frames_left"] + c["cmd_frames_right"]) > 0]
    t = t[t >= 0.0]
    if t.size < 2:
        if not state_in(c["state"], CYCLE_STATES).any():
            # as cycle.frames: no tick is due a command outside those states
            return CheckResult(name, "not_run", "could not run: the controller was never in "
                               "a state that commands its drives (they did not come up), so "
                               "no motion tick reached the bus", None, None, bound)
        return CheckResult(name, "fail", f"{t.size} motion ticks with commands observed: "
                           "no period to judge", None, None, bound)
    late, k = tick_lateness_ns(t, period_ns)
    p99, worst = float(np.percentile(late, 99)), float(late.max())
    dk = np.diff(k)
    unseen = int((dk[(dk > 1) & (dk <= MAX_GAP_TICKS)] - 1).sum())
    gaps = np.diff(t)
    med_ns = float(np.median(gaps[gaps <= MAX_GAP_TICKS * period_ns / NS_PER_S])) * NS_PER_S \
        if (gaps <= MAX_GAP_TICKS * period_ns / NS_PER_S).any() else float("nan")
    rate_ok = bool(abs(med_ns - period_ns) <= bound)
    ok = p99 <= bound and rate_ok
    own = program_summary(log_path) if log_path is not None else None
    own_txt = ("; the program's own log: jitter p99 "
               f"{own['motion_jitter_p99_ns'] / 1e3:.0f} us, {own['overruns']} overruns"
               if own and "motion_jitter_p99_ns" in own else "")
    detail = (f"seen on the bus: {t.size} motion ticks, lateness behind the tick grid p99 "
              f"{p99 / 1e3:.0f} us (max {worst / 1e3:.0f} us) {'<=' if p99 <= bound else '>'} "
              f"{bound / 1e3:.0f} us (jitter_bound_ns {params.jitter_bound_ns / 1e3:.0f} + "
              f"observation.send_spread_ns {spread / 1e3:.0f}); median period "
              f"{med_ns / 1e3:.0f} us of {period_ns / 1e3:.0f}"
              f"{'' if rate_ok else ' (wrong rate)'}; {unseen} ticks not seen (skipped or "
              f"lost; not judged){own_txt}")
    return CheckResult(name, "pass" if ok else "fail", detail, None, p99, bound)


def send_spread_check(signals: Signals, spread_s: np.ndarray, bound_s: float,
                      cut: Sequence[tuple[float, float]] = ()) -> CheckResult:
    """``cycle.send_spread`` (see the module docstring): each judged tick's command spread
    (``spread_s``, s, one per row of ``signals``) within ``bound_s``; ticks inside the
    ``cut`` intervals (``[from, to)`` s of run time) are counted, not judged."""
    name = "cycle.send_spread"
    c = signals.columns
    t = c["t_s"]
    if spread_s.shape != t.shape:
        raise ValueError(f"{spread_s.size} command spreads for {t.size} rows")
    in_states = state_in(c["state"], CYCLE_STATES)
    if not in_states.any():
        return CheckResult(name, "not_run", "could not run: the controller was never in a "
                           "state that commands its drives, so no tick's commands reached "
                           "the bus", None, None, bound_s)
    judged = in_states & ((c["cmd_frames_left"] + c["cmd_frames_right"]) > 0)
    in_cut = np.zeros(t.size, dtype=bool)
    for lo, hi in cut:
        in_cut |= (t >= lo) & (t < hi)
    n_cut = int((judged & in_cut).sum())
    judged &= ~in_cut
    cut_txt = f" ({n_cut} ticks {CUT_TEXT})" if n_cut else ""
    if not judged.any():
        return CheckResult(name, "fail", f"no tick with commands observed{cut_txt}", None,
                           None, bound_s)
    spread = np.where(judged, spread_s, 0.0)
    worst = int(np.argmax(spread))
    late = judged & (spread_s > bound_s)
    if late.any():
        first = int(np.flatnonzero(late)[0])
        return CheckResult(
            name, "fail", f"the tick at t = {t[first]:.5f} s sent its second command "
            f"{spread_s[first] * 1e3:.2f} ms after its first (> {bound_s * 1e3:.2f} ms: half "
            f"a motion period plus the delivery tolerance; the program stalled between its "
            f"sends); {int(late.sum())} of {int(judged.sum())} ticks so late, the worst "
            f"{spread[worst] * 1e3:.2f} ms at t = {t[worst]:.5f} s{cut_txt}",
            float(t[first]), float(spread[worst]), bound_s)
    return CheckResult(name, "pass", f"each of {int(judged.sum())} ticks sent its commands "
                       f"within {bound_s * 1e3:.2f} ms (the worst {spread[worst] * 1e3:.3f} ms "
                       f"at t = {t[worst]:.5f} s){cut_txt}", None, float(spread[worst]),
                       bound_s)


__all__ = ["observed_cycle_check", "program_log_record", "program_realtime", "program_summary",
           "send_spread_check", "tick_lateness_ns"]
