"""The scheduler's timing records: per-task statistics (:class:`TaskStats`), recorded
latencies (:class:`LatencyStats`) and the fixed-size int64 rings they are computed
from (:class:`StatsRing`: one C-level store a call, cheap enough for 500 Hz). Times in
ns. :class:`~firmware_bridge.scheduler.Scheduler` fills them."""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import numpy as np

_MIN_INT64 = -(1 << 63)


@dataclass(frozen=True, slots=True)
class TaskStats:
    """Timing of one task. Times in ns; percentiles are NaN when there is no sample.

    ``period_*`` are between consecutive actual starts; ``jitter_*`` are
    actual start − deadline. Percentiles cover the last ``window`` calls;
    ``calls``, ``*_max_ns``, ``overruns`` and ``missed`` cover the whole run.
    """

    name: str
    rate_hz: int
    calls: int
    window: int
    period_p50_ns: float
    period_p99_ns: float
    period_max_ns: int
    jitter_p50_ns: float
    jitter_p99_ns: float
    jitter_max_ns: int
    overruns: int
    missed: int


@dataclass(frozen=True, slots=True)
class LatencyStats:
    """Recorded latencies (e.g. sample-to-command) for one name, ns."""

    name: str
    count: int
    p50_ns: float
    p99_ns: float
    max_ns: int


class StatsRing:
    """A fixed-size ring of int64 values (append is one C-level store)."""

    __slots__ = ("buf", "mask", "max", "n")

    def __init__(self, capacity: int) -> None:
        self.buf = array("q", bytes(8 * capacity))
        self.mask = capacity - 1
        self.n = 0
        self.max = _MIN_INT64

    def append(self, value: int) -> None:
        self.buf[self.n & self.mask] = value
        self.n += 1
        if value > self.max:  # noqa: PLR1730 (hot path: max() costs a call)
            self.max = value

    def ordered(self) -> np.ndarray:
        """The kept values, oldest first (int64 copy)."""
        return ordered_ring(self.buf, self.n, self.mask)


def ordered_ring(buf: array, n: int, mask: int) -> np.ndarray:
    """The last min(n, mask + 1) values written to ring ``buf``, oldest first."""
    arr = np.frombuffer(buf, dtype=np.int64)
    if n <= mask + 1:
        return arr[:n].copy()
    return np.roll(arr, -(n & mask))


def percentile(values: np.ndarray, q: float) -> float:
    """The ``q``-th percentile of ``values``, NaN when there are none."""
    return float(np.percentile(values, q)) if values.size else math.nan


__all__ = ["LatencyStats", "StatsRing", "TaskStats", "ordered_ring", "percentile"]
