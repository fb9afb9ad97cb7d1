"""One scheduler for every periodic task, on a simulated or a wall clock.

Deadlines are integers: deadline ``k`` of a task is
``phase_ns + (k * 1_000_000_000) // rate_hz`` (ns), computed from ``k`` each
time, never accumulated, so 150 Hz and 500 Hz tasks run for any length of time
without drift. Tasks due at the same instant run in ascending ``order``, then
in the order they were added. Internally a binary heap keyed by
``(deadline_ns, order, insertion_seq)``.

Each call gets the time it actually started (ns): on a :class:`SimClock` this
is exactly the deadline; on a :class:`WallClock` it is a little after.

Statistics per task, cheap enough for 500 Hz: each call writes its start time
and its jitter (actual start − deadline, ns) into fixed-size ring buffers
(``array('q')``, :mod:`firmware_bridge.task_stats`); percentiles are computed on demand by :meth:`Scheduler.stats`
over the last ``stats_window`` calls, while ``calls``, the maxima, ``overruns``
and ``missed`` are exact over the whole run.

Overruns (only possible on a wall clock, or if a simulated task is late): a
call that starts after the task's *next* deadline counts one overrun; the
deadlines it passed are skipped (counted in ``missed``), never run as a burst.

Event tasks (:meth:`Scheduler.add_event_task`) run when something happens: at
the deadline the task itself gives after each call (the next sample of a replay;
a timeout), and on a wall clock also as soon as a file descriptor it names is
readable (a datagram, a finished ADC scan). The wall-clock loop waits for "the
next deadline or a readable descriptor, whichever first"
(:meth:`~firmware_bridge.clock.Clock.wait_until`); a descriptor found readable at
a deadline is served before that deadline's call. In simulated time a descriptor
is looked at after each call and served at that call's time (a task that sent a
datagram to a watched socket: the sample arrives when it was sent).
"""

from __future__ import annotations

import heapq
import select
from array import array
from collections.abc import Callable

import numpy as np

from firmware_bridge.clock import NS_PER_S, Clock, SimClock
from firmware_bridge.task_stats import LatencyStats, StatsRing, TaskStats, ordered_ring, percentile

DEFAULT_STATS_WINDOW = 1 << 16  # calls kept for percentiles (~131 s at 500 Hz)
_NO_LIMIT = 1 << 63


class _Task:
    __slots__ = (
        "calls",
        "fd",
        "fn",
        "jitters",
        "k",
        "last_start",
        "missed",
        "name",
        "next_fn",
        "order",
        "overruns",
        "period_max",
        "phase_ns",
        "rate_hz",
        "seq",
        "starts",
    )

    def __init__(self, name: str, rate_hz: int, fn: Callable[[int], None], phase_ns: int,
                 order: int, seq: int, window: int) -> None:
        self.name = name
        self.rate_hz = rate_hz
        self.fn = fn
        self.phase_ns = phase_ns
        self.order = order
        self.seq = seq
        self.k = 0
        self.calls = 0
        self.last_start = 0
        self.period_max = 0
        self.overruns = 0
        self.missed = 0
        self.starts = array("q", bytes(8 * window))
        self.jitters = StatsRing(window)
        #: an event task's own next deadline after a call (None: a periodic task)
        self.next_fn: Callable[[int], int | None] | None = None
        self.fd: int | None = None

    def deadline(self, k: int) -> int:
        return self.phase_ns + (k * NS_PER_S) // self.rate_hz

    def first_k_at_or_after(self, t_ns: int) -> int:
        """Smallest k >= 0 with deadline(k) >= t_ns (exact integer arithmetic)."""
        c = t_ns - self.phase_ns
        if c <= 0:
            return 0
        return -((-c * self.rate_hz) // NS_PER_S)

    def last_k_at_or_before(self, t_ns: int) -> int:
        """Largest k with deadline(k) <= t_ns (t_ns >= phase_ns)."""
        return ((t_ns - self.phase_ns + 1) * self.rate_hz - 1) // NS_PER_S


class Scheduler:
    """Periodic tasks from integer-nanosecond deadlines on one clock.

    Args:
        clock: :class:`SimClock` (jumps to each deadline; deterministic) or
            :class:`WallClock` (sleeps, then spins).
        stats_window: calls kept per task for the percentiles (a power of two).

    Raises:
        ValueError: ``stats_window`` is not a positive power of two.
    """

    def __init__(self, clock: Clock, *, stats_window: int = DEFAULT_STATS_WINDOW) -> None:
        if stats_window <= 0 or stats_window & (stats_window - 1):
            raise ValueError(f"stats_window must be a power of two (got {stats_window})")
        self.clock = clock
        self._window = stats_window
        self._heap: list[tuple[int, int, int, _Task]] = []
        self._tasks: dict[str, _Task] = {}
        self._latency: dict[str, StatsRing] = {}
        self._seq = 0
        self._stop = False
        self._running = False
        self._cur: tuple[int, int, int, _Task] | None = None  # key of the running call
        self._watched: list[_Task] = []  # event tasks with a file descriptor

    # -- building ------------------------------------------------------------
    def add_task(self, name: str, rate_hz: int, fn: Callable[[int], None], *,
                 phase_ns: int = 0, order: int = 0) -> None:
        """Add a periodic task; allowed before and during :meth:`run` (from a task).

        ``fn(now_ns)`` is called at ``phase_ns + (k * 1e9) // rate_hz`` for
        k = 0, 1, ... (ns). A task added while running gets only the
        deadlines that are still ahead on the timeline: not before the current
        instant, and at the current instant only if it sorts after the running
        call (``order`` at least the running task's).

        Raises:
            ValueError: duplicate name, rate not in 1..1e9 Hz, or negative phase.
        """
        if name in self._tasks:
            raise ValueError(f"task {name!r} already added")
        if not isinstance(rate_hz, int) or not 0 < rate_hz <= NS_PER_S:
            raise ValueError(f"task {name!r}: rate_hz must be an int in 1..1e9 (got {rate_hz})")
        if phase_ns < 0:
            raise ValueError(f"task {name!r}: phase_ns must be >= 0 (got {phase_ns})")
        task = _Task(name, rate_hz, fn, int(phase_ns), int(order), self._seq, self._window)
        self._seq += 1
        if self._cur is not None:
            now, cur_order, _, _ = self._cur
            k = task.first_k_at_or_after(now)
            if task.deadline(k) == now and task.order < cur_order:
                k += 1
        else:
            k = task.first_k_at_or_after(self.clock.now_ns())
        task.k = k
        self._tasks[name] = task
        heapq.heappush(self._heap, (task.deadline(k), task.order, task.seq, task))

    def add_event_task(self, name: str, fn: Callable[[int], None],
                       next_ns: Callable[[int], int | None], *, rate_hz: int,
                       fd: int | None = None, order: int = 0) -> None:
        """Add a task that runs when something happens; allowed before :meth:`run`.

        ``fn(now_ns)`` runs at the deadline ``next_ns(after_ns)`` gives: the task's
        first deadline strictly after ``after_ns`` (ns), asked when the task is added
        (``after_ns`` = now - 1) and after each call (``after_ns`` = the call's start),
        or None: no deadline (only ``fd`` wakes it). With ``fd`` on a wall clock, it
        also runs as soon as ``fd`` is readable (``fn`` must consume what made it
        so). Due at one instant with other tasks, it runs by ``order`` as they do.
        ``rate_hz`` is its nominal rate (for :meth:`stats`; no deadline comes from it).

        Raises:
            ValueError: duplicate name, or rate not in 1..1e9 Hz.
            RuntimeError: called while running.
        """
        if self._running:
            raise RuntimeError("add_event_task: not while the scheduler runs")
        if name in self._tasks:
            raise ValueError(f"task {name!r} already added")
        if not isinstance(rate_hz, int) or not 0 < rate_hz <= NS_PER_S:
            raise ValueError(f"task {name!r}: rate_hz must be an int in 1..1e9 (got {rate_hz})")
        task = _Task(name, rate_hz, fn, 0, int(order), self._seq, self._window)
        self._seq += 1
        task.next_fn = next_ns
        task.fd = fd
        self._tasks[name] = task
        if fd is not None:
            self._watched.append(task)
        self._schedule_event(task, next_ns(self.clock.now_ns() - 1))

    def _schedule_event(self, task: _Task, deadline_ns: int | None) -> None:
        """(Re)place an event task's heap entry at ``deadline_ns`` (None: none)."""
        heap = self._heap
        for i, entry in enumerate(heap):
            if entry[3] is task:
                heap[i] = heap[-1]
                heap.pop()
                heapq.heapify(heap)
                break
        if deadline_ns is not None:
            heapq.heappush(heap, (deadline_ns, task.order, task.seq, task))

    def _next_event(self, task: _Task, start_ns: int) -> int | None:
        assert task.next_fn is not None
        nd = task.next_fn(start_ns)
        if nd is not None and nd <= start_ns:
            raise RuntimeError(f"task {task.name!r}: next deadline {nd} ns is not after its "
                               f"call at {start_ns} ns")
        return nd

    def record_latency(self, name: str, ns: int) -> None:
        """Record one latency sample (ns) under ``name``, e.g. sample-to-command."""
        ring = self._latency.get(name)
        if ring is None:
            ring = self._latency[name] = StatsRing(self._window)
        ring.append(int(ns))

    # -- running -------------------------------------------------------------
    def stop(self) -> None:
        """Make :meth:`run` return after the call in progress (callable from a task)."""
        self._stop = True

    def run(self, until_ns: int | None = None) -> None:
        """Run due tasks in deadline order until ``until_ns`` or :meth:`stop`.

        ``until_ns`` is exclusive: every deadline ``< until_ns`` runs, none at
        or after it; then the clock is advanced (or waits) to ``until_ns``, so
        ``run(a); run(b)`` equals ``run(b)``. ``None`` runs until :meth:`stop`
        (or forever). After :meth:`stop` the clock stays at the last call.
        Exceptions from a task propagate; the schedule stays consistent.

        Raises:
            RuntimeError: called again from inside a task.
        """
        if self._running:
            raise RuntimeError("Scheduler.run is not re-entrant")
        self._running = True
        self._stop = False
        limit = _NO_LIMIT if until_ns is None else until_ns
        try:
            if type(self.clock) is SimClock:
                self._loop_sim(self.clock, limit)
            else:
                self._loop_wall(self.clock, limit)
        finally:
            self._running = False
            self._cur = None
        if not self._stop and until_ns is not None:
            self.clock.sleep_until(until_ns)

    def _loop_sim(self, clock: SimClock, limit: int) -> None:
        heap = self._heap
        replace = heapq.heapreplace
        while heap and not self._stop:
            entry = heap[0]
            d, order, seq, task = entry
            if d >= limit:
                return
            if d > clock.t_ns:  # noqa: PLR1730 (hot path: max() costs a call)
                clock.t_ns = d
            start = clock.t_ns
            self._cur = entry
            task.fn(start)
            # per-call accounting, inlined (see _account): this loop is the hot path
            i = task.calls
            jit = task.jitters
            slot = i & jit.mask
            task.starts[slot] = start
            if i and start - task.last_start > task.period_max:
                task.period_max = start - task.last_start
            task.last_start = start
            task.calls = jit.n = i + 1
            lag = start - d
            jit.buf[slot] = lag
            if lag > jit.max:  # noqa: PLR1730 (hot path)
                jit.max = lag
            if task.next_fn is not None:  # an event task: its own next deadline
                end = self._next_event(task, start)
                if end is None:
                    heapq.heappop(heap)
                else:
                    replace(heap, (end, order, seq, task))
            else:
                k = task.k + 1
                nd = task.phase_ns + (k * NS_PER_S) // task.rate_hz
                if start > nd:
                    nd = self._skip(task, start)
                else:
                    task.k = k
                replace(heap, (nd, order, seq, task))
            if self._watched:  # a descriptor this call made readable: served at its time
                self._serve_ready(clock, 0.0)

    def _serve_ready(self, clock: Clock, timeout_s: float) -> bool:
        """Serve the watched event tasks whose descriptor is readable within
        ``timeout_s`` (s; 0: now); True if any was."""
        fds = [t.fd for t in self._watched if t.fd is not None]
        ready, _, _ = select.select(fds, (), (), timeout_s)
        if ready:
            self._serve(clock, [t for t in self._watched if t.fd in ready])
        return bool(ready)

    def _loop_wall(self, clock: Clock, limit: int) -> None:
        heap = self._heap
        replace = heapq.heapreplace
        watched = self._watched
        fds = [t.fd for t in watched if t.fd is not None]
        while (heap or fds) and not self._stop:
            if heap and heap[0][0] < limit:
                entry = heap[0]
                d, order, seq, task = entry
            elif fds and limit < _NO_LIMIT:
                d, task = limit, None  # nothing due before the end: serve arrivals until it
            elif fds:
                d, task = _NO_LIMIT, None
            else:
                return
            if fds:
                ready = clock.wait_until(d, fds)
                if ready:
                    self._serve(clock, [t for t in watched if t.fd in ready])
                    continue
            else:
                clock.sleep_until(d)
            if task is None:
                return
            start = clock.now_ns()
            self._cur = entry
            task.fn(start)
            self._account(task, d, start)
            if task.next_fn is not None:
                end = self._next_event(task, start)
                if end is None:
                    heapq.heappop(heap)
                else:
                    replace(heap, (end, order, seq, task))
                continue
            k = task.k + 1
            nd = task.phase_ns + (k * NS_PER_S) // task.rate_hz
            if start > nd:
                nd = self._skip(task, start)
            else:
                task.k = k
            replace(heap, (nd, order, seq, task))

    def _serve(self, clock: Clock, tasks: list[_Task]) -> None:
        """Run event tasks whose descriptor is readable, now (by order), each followed by
        its own next deadline; their jitter is 0 (the arrival is the deadline)."""
        for task in sorted(tasks, key=lambda t: (t.order, t.seq)):
            start = clock.now_ns()
            self._cur = (start, task.order, task.seq, task)
            task.fn(start)
            self._account(task, start, start)
            self._schedule_event(task, self._next_event(task, start))
            if self._stop:
                return

    @staticmethod
    def _account(task: _Task, deadline_ns: int, start_ns: int) -> None:
        i = task.calls
        jit = task.jitters
        task.starts[i & jit.mask] = start_ns
        if i:
            p = start_ns - task.last_start
            if p > task.period_max:  # noqa: PLR1730 (hot path: max() costs a call)
                task.period_max = p
        task.last_start = start_ns
        task.calls = i + 1
        jit.append(start_ns - deadline_ns)

    @staticmethod
    def _skip(task: _Task, start_ns: int) -> int:
        """A call started after the task's next deadline: count it, skip the passed ones."""
        m = task.last_k_at_or_before(start_ns)
        task.overruns += 1
        task.missed += m - task.k
        task.k = m + 1
        return task.deadline(m + 1)

    # -- reporting -----------------------------------------------------------
    def stats(self) -> dict[str, TaskStats]:
        """Per-task timing statistics (see :class:`TaskStats`), by task name."""
        out: dict[str, TaskStats] = {}
        for name, t in self._tasks.items():
            jit = t.jitters
            n = min(t.calls, jit.mask + 1)
            starts = ordered_ring(t.starts, t.calls, jit.mask)
            periods = np.diff(starts) if n > 1 else np.empty(0, np.int64)
            jitters = jit.ordered()
            out[name] = TaskStats(
                name=name, rate_hz=t.rate_hz, calls=t.calls, window=n,
                period_p50_ns=percentile(periods, 50), period_p99_ns=percentile(periods, 99),
                period_max_ns=t.period_max,
                jitter_p50_ns=percentile(jitters, 50), jitter_p99_ns=percentile(jitters, 99),
                jitter_max_ns=jit.max if t.calls else 0,
                overruns=t.overruns, missed=t.missed,
            )
        return out

    def latency_stats(self) -> dict[str, LatencyStats]:
        """Statistics of every name given to :meth:`record_latency`."""
        out: dict[str, LatencyStats] = {}
        for name, ring in self._latency.items():
            vals = ring.ordered()
            out[name] = LatencyStats(name, ring.n, percentile(vals, 50), percentile(vals, 99), ring.max)
        return out


__all__ = ["DEFAULT_STATS_WINDOW", "Scheduler"]
