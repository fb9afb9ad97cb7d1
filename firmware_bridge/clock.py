"""Clocks for the scheduler: simulated (jumps) and wall (sleep, then spin).

Time is integer nanoseconds since the run started. Nothing below the
scheduler reads a clock; tasks get the time as an argument.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod

NS_PER_S = 1_000_000_000


class Clock(ABC):
    """A monotonic time source that the scheduler can wait on."""

    @abstractmethod
    def now_ns(self) -> int:
        """Current time, integer ns since the run started."""

    @abstractmethod
    def sleep_until(self, deadline_ns: int) -> None:
        """Return at (or, on a wall clock, just after) ``deadline_ns``; at once if past."""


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
    little CPU for a wake-up within microseconds of the deadline.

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


__all__ = ["NS_PER_S", "Clock", "SimClock", "WallClock"]
