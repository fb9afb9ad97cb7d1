"""Clocks for the scheduler: simulated (jumps) and wall (sleep, then spin).

Time is integer nanoseconds since the run started. Nothing below the
scheduler reads a clock; tasks get the time as an argument.
"""

from __future__ import annotations

import select
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence

NS_PER_S = 1_000_000_000


class Clock(ABC):
    """A monotonic time source that the scheduler can wait on."""

    @abstractmethod
    def now_ns(self) -> int:
        """Current time, integer ns since the run started."""

    @abstractmethod
    def sleep_until(self, deadline_ns: int) -> None:
        """Return at (or, on a wall clock, just after) ``deadline_ns``; at once if past."""

    def wait_until(self, deadline_ns: int, fds: Sequence[int]) -> list[int]:
        """Wait until ``deadline_ns`` or until one of ``fds`` is readable, whichever comes
        first; returns the readable ones ([] at the deadline). Here (no real time to
        wait in): :meth:`sleep_until`, and nothing is readable."""
        self.sleep_until(deadline_ns)
        return []


class SimClock(Clock):
    """Simulated time: ``sleep_until`` jumps to the deadline; never goes backwards.

    Args:
        start_ns: the initial time (ns).
    """

    __slots__ = ("t_ns",)

    def __init__(self, start_ns: int = 0) -> None:
        self.t_ns = int(start_ns)

    def now_ns(self) -> int:
        return self.t_ns

    def sleep_until(self, deadline_ns: int) -> None:
        self.t_ns = max(self.t_ns, deadline_ns)


class WallClock(Clock):
    """Real time from ``time.perf_counter_ns``.

    ``sleep_until`` sleeps with ``time.sleep`` until ``spin_ns`` before the
    deadline, then busy-waits on ``perf_counter_ns`` for the rest, trading a
    little CPU for a wake-up within microseconds of the deadline. ``wait_until``
    does the same while watching file descriptors (a sample's arrival).

    Time zero is the first time the clock is read (``now_ns`` or
    ``sleep_until``), so setting up the run does not count as lateness.

    Args:
        spin_ns: the busy-wait margin before each deadline (ns, >= 0); the
            vehicle file gives it as ``motion.wall_spin_ns``.

    Raises:
        ValueError: ``spin_ns`` is negative.
    """

    __slots__ = ("_origin", "spin_ns")

    def __init__(self, spin_ns: int) -> None:
        if spin_ns < 0:
            raise ValueError(f"spin_ns must be >= 0 (got {spin_ns})")
        self.spin_ns = int(spin_ns)
        self._origin: int | None = None

    def _start(self) -> int:
        if self._origin is None:
            self._origin = time.perf_counter_ns()
        return self._origin

    def now_ns(self) -> int:
        origin = self._start()
        return time.perf_counter_ns() - origin

    def sleep_until(self, deadline_ns: int) -> None:
        target = self._start() + deadline_ns
        remaining = target - time.perf_counter_ns()
        if remaining > self.spin_ns:
            time.sleep((remaining - self.spin_ns) / NS_PER_S)
        while time.perf_counter_ns() < target:
            pass

    def wait_until(self, deadline_ns: int, fds: Sequence[int]) -> list[int]:
        """As :meth:`sleep_until`, but return as soon as one of ``fds`` is readable (the
        readable ones; [] at the deadline): ``select`` (microsecond timeouts) until
        ``spin_ns`` before the deadline, then busy-polling the descriptors, and one
        last poll at the deadline (what arrived by then is served first)."""
        if not fds:
            self.sleep_until(deadline_ns)
            return []
        target = self._start() + deadline_ns
        remaining = target - time.perf_counter_ns()
        if remaining > self.spin_ns:
            ready, _, _ = select.select(fds, (), (), (remaining - self.spin_ns) / NS_PER_S)
            if ready:
                return ready
        while True:
            ready, _, _ = select.select(fds, (), (), 0)
            if ready or time.perf_counter_ns() >= target:
                return ready


__all__ = ["NS_PER_S", "Clock", "SimClock", "WallClock"]
