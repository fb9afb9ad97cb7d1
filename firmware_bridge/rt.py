"""Real-time hygiene of a wall-clock loop: garbage collection only in slack time,
SCHED_FIFO, CPU affinity and locked memory, each where the system permits.

Shared by the vehicle program (``qolo-controller``) and the bench (``hil bench``).
Every request reports what happened as text (granted, refused with the reason,
not requested), for the log and the report; nothing here raises for a refusal.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import os
import signal
import threading
import time
from collections.abc import Iterator
from types import FrameType
from typing import Any

from firmware_bridge.clock import NS_PER_S, WallClock

#: mlockall(2) flags (linux/mman.h)
MCL_CURRENT, MCL_FUTURE = 1, 2


class SlackGc:
    """Generation-0 collections only in slack time (the loop runs with gc disabled).

    As a scheduler task: collect when the next deadline of any of ``rates_hz`` is
    at least ``min_slack_ns`` away, else skip. Durations in ns.
    """

    def __init__(self, clock: WallClock, rates_hz: tuple[int, ...], min_slack_ns: int) -> None:
        self.clock, self.rates, self.min_slack_ns = clock, rates_hz, min_slack_ns
        self.collections = self.skipped = self.max_ns = self.total_ns = 0

    @staticmethod
    def next_deadline(now_ns: int, rate_hz: int) -> int:
        """The first deadline ``k * 1e9 // rate_hz`` strictly after ``now_ns``."""
        k = now_ns * rate_hz // NS_PER_S
        while k * NS_PER_S // rate_hz <= now_ns:
            k += 1
        return k * NS_PER_S // rate_hz

    def task(self, t_ns: int) -> None:
        now = self.clock.now_ns()
        if min(self.next_deadline(now, r) for r in self.rates) - now < self.min_slack_ns:
            self.skipped += 1
            return
        t0 = time.perf_counter_ns()
        gc.collect(generation=0)
        d = time.perf_counter_ns() - t0
        self.collections += 1
        self.total_ns += d
        self.max_ns = max(self.max_ns, d)

    def figures(self) -> dict[str, Any]:
        return {"mode": "gc.freeze() after start-up, gc.disable() in the loop, generation-0 "
                "collections in slack time", "collections": self.collections,
                "skipped": self.skipped, "max_collect_ns": self.max_ns,
                "total_collect_ns": self.total_ns}


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """Collect everything, freeze it (never scanned again) and disable gc; undo after."""
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()


def apply_realtime(rt_priority: int | None, cpu: int | None) -> dict[str, str]:
    """Ask for SCHED_FIFO ``rt_priority`` and pin to ``cpu``, where permitted; says what
    happened per request (e.g. ``"refused: [Errno 1] Operation not permitted"``)."""
    out = {"sched_fifo": "not requested", "affinity": "not requested"}
    if rt_priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
            out["sched_fifo"] = f"priority {rt_priority}"
        except (OSError, AttributeError, ValueError) as err:
            out["sched_fifo"] = f"SCHED_FIFO refused: {err}"
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            out["affinity"] = f"cpu {cpu}"
        except (OSError, AttributeError, ValueError) as err:
            out["affinity"] = f"affinity refused: {err}"
    return out


def threads_realtime(priority: int) -> str:
    """SCHED_FIFO ``priority`` for every other thread of this process below it (not
    real-time, or at a lower real-time priority), where permitted; says how many. The
    program calls it once it has its own priority, with one below its loop's: a thread
    started before (the ADS1256 scan thread, opened with the ADC) keeps the policy it was
    born with (inherited from whoever started the program), and below the other load on
    the vehicle computer it is starved (the stream goes stale)."""
    me = threading.get_native_id()
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{os.getpid()}/task")]
    except (OSError, ValueError) as err:
        return f"refused: {err}"
    done = refused = 0
    for tid in tids:
        if tid == me:
            continue
        try:
            if (os.sched_getscheduler(tid) != os.SCHED_FIFO
                    or os.sched_getparam(tid).sched_priority < priority):
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                done += 1
        except OSError:   # gone meanwhile, or not permitted
            refused += 1
    return f"{done} at priority {priority}" + (f", {refused} refused" if refused else "")


class StopRequest:
    """SIGINT/SIGTERM as a request: the first sets :attr:`name`; a second raises
    :class:`KeyboardInterrupt` (stop at once). Use :meth:`installed` as a context."""

    def __init__(self) -> None:
        self.name: str | None = None

    @property
    def requested(self) -> bool:
        return self.name is not None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.name is not None:
            raise KeyboardInterrupt
        self.name = signal.Signals(signum).name

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopRequest]:
        old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, h in old.items():
                signal.signal(s, h)


def describe_realtime(rt: dict[str, str]) -> str:
    """The real-time set-up as one labelled line, ``key=value`` per request in the order
    given (``sched_fifo=priority 30; affinity=not requested; mlockall=locked``): the
    same keys as the JSON log's fields and the bench report's ``realtime``."""
    return "; ".join(f"{k}={v}" for k, v in rt.items())


def lock_memory() -> str:
    """``mlockall(MCL_CURRENT | MCL_FUTURE)`` where permitted (no page faults in the
    loop); returns ``"locked"`` or why not."""
    name = ctypes.util.find_library("c")
    if name is None:
        return "mlockall refused: no C library found"
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            return f"mlockall refused: [Errno {err}] {os.strerror(err)}"
    except (OSError, AttributeError) as err:
        return f"mlockall refused: {err}"
    return "locked"


__all__ = ["SlackGc", "StopRequest", "apply_realtime", "describe_realtime", "gc_paused",
           "lock_memory", "threads_realtime"]
