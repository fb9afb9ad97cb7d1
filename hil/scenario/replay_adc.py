"""ReplayAdc: the controller's ADC interface over precomputed arrays.

The bench computes every sample of a scenario up front (rider model, raw
segments or a recorded CSV, faults applied) as ``t_ns`` (T,) and ``values``
(T, n); the controller then reads forward in time. A per-sample ``frozen``
mask injects a stale sensor: while frozen, :meth:`ReplayAdc.read` keeps
returning the last sample taken before the freeze, with its old ``t_ns``, so
the controller's stale-sample check sees the age grow.

Both know every sample time ahead (:meth:`~firmware_bridge.adc.AdcSource.next_sample_ns`:
the intent step runs at each sample taken, never at a frozen one) and measure
nothing (their :meth:`~firmware_bridge.adc.AdcSource.figures` are empty); closing
one lets go of its samples (and of a block stream's source).
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Generator, Iterable, Sequence

import numpy as np

from firmware_bridge.adc import AdcSample, AdcSource
from firmware_bridge.clock import NS_PER_S

_GALLOP = 8  # forward steps tried before a binary search


def sample_times_ns(rate_hz: int, until_ns: int, phase_ns: int = 0) -> np.ndarray:
    """ADC sample instants ``phase + (k·1e9)//rate < until_ns`` (int64 ns, exact)."""
    c = until_ns - phase_ns
    n = 0 if c <= 0 else (c * rate_hz - 1) // NS_PER_S + 1
    k = np.arange(n, dtype=np.int64)
    return phase_ns + (k * NS_PER_S) // rate_hz


class ReplayAdc(AdcSource):
    """An :class:`AdcSource` replaying (t_ns, values) arrays.

    Args:
        channels: channel names, the column order of ``values``.
        t_ns: sample times (T,), integer ns, strictly increasing.
        values: (T, len(channels)) values, ADC units.
        frozen: optional (T,) bool mask; where True, the sample is not taken
            (the previous unfrozen one stays the newest).

    Raises:
        ValueError: shapes disagree or ``t_ns`` is not strictly increasing.
    """

    knows_sample_times = True

    def __init__(self, channels: Sequence[str], t_ns: np.ndarray, values: np.ndarray,
                 frozen: np.ndarray | None = None) -> None:
        self.channels = tuple(channels)
        t = np.asarray(t_ns)
        vals = np.asarray(values, dtype=float)
        if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
            raise ValueError("t_ns must be a 1-D integer array (ns)")
        if vals.shape != (t.shape[0], len(self.channels)):
            raise ValueError(f"values must have shape ({t.shape[0]}, {len(self.channels)}), "
                             f"got {vals.shape}")
        if t.size > 1 and not (np.diff(t) > 0).all():
            raise ValueError("t_ns must be strictly increasing")
        src = np.arange(t.shape[0], dtype=np.int64)
        if frozen is not None:
            fr = np.asarray(frozen, dtype=bool)
            if fr.shape != t.shape:
                raise ValueError(f"frozen must have shape {t.shape}, got {fr.shape}")
            src = np.maximum.accumulate(np.where(fr, -1, src))
        self._t = t.astype(np.int64).tolist()  # Python ints: cheap scalar access
        self._src = src.tolist()  # the sample actually returned at each index (-1: none)
        #: the times of the samples taken (not frozen), for next_sample_ns
        self._taken = t[src == np.arange(t.shape[0])].astype(np.int64).tolist()
        self._next_i = 0  # index into _taken of the last answer (forwards: O(1) amortised)
        self._values = vals
        self._cursor = -1  # index of the newest t_ns <= last now_ns
        self._cached: AdcSample | None = None
        self._cached_src = -1

    def __len__(self) -> int:
        return len(self._t)

    def _index(self, now_ns: int) -> int:
        """Index of the newest t_ns <= now_ns (-1 if none): O(1) amortised forwards."""
        t = self._t
        i = self._cursor
        n = len(t)
        if i >= 0 and t[i] > now_ns:  # went back in time: search from the start
            i = bisect.bisect_right(t, now_ns) - 1
        else:
            for _ in range(_GALLOP):
                if i + 1 < n and t[i + 1] <= now_ns:
                    i += 1
                else:
                    break
            else:
                i = bisect.bisect_right(t, now_ns, lo=i) - 1
        self._cursor = i
        return i

    def next_sample_ns(self, after_ns: int) -> int | None:
        """The time of the first sample taken (not frozen) after ``after_ns``, or None."""
        taken = self._taken
        n = len(taken)
        i = self._next_i  # the first index past the last answer's after_ns
        if i > 0 and taken[i - 1] > after_ns:  # went back in time: search from the start
            i = bisect.bisect_right(taken, after_ns)
        else:
            for _ in range(_GALLOP):
                if i < n and taken[i] <= after_ns:
                    i += 1
                else:
                    break
            else:
                i = bisect.bisect_right(taken, after_ns, lo=i)
        self._next_i = i
        return taken[i] if i < n else None

    def read(self, now_ns: int) -> AdcSample | None:
        """The newest (unfrozen) sample taken at or before ``now_ns``, or None."""
        i = self._index(now_ns)
        if i < 0:
            return None
        j = self._src[i]
        if j < 0:
            return None
        if j != self._cached_src:
            self._cached = AdcSample(self._t[j], tuple(self._values[j].tolist()))
            self._cached_src = j
        return self._cached

    def _release(self) -> None:
        """Let go of the samples (a read after this finds none)."""
        self._t, self._src, self._taken = [], [], []
        self._values = np.empty((0, len(self.channels)))
        self._cursor, self._cached, self._cached_src, self._next_i = -1, None, -1, 0


class BlockReplayAdc(AdcSource):
    """A :class:`ReplayAdc` over samples that arrive in blocks (``(t_ns, values,
    frozen)``, in time order, e.g. :class:`hil.scenario.stimulus.StreamedStimulus`): the same
    samples served at the same reads, with one block in memory (and the blocks after
    it that :meth:`next_sample_ns` had to look into: more only while a frozen stretch
    spans a whole block). Reads go forward in time (the controller's); a frozen
    stretch at a block's start keeps serving the previous block's newest sample.

    Raises:
        ValueError: a block is malformed (as :class:`ReplayAdc`), or a read goes back
            before the current block.
    """

    knows_sample_times = True

    def __init__(self, channels: Sequence[str],
                 blocks: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        self.channels = tuple(channels)
        self._blocks = iter(blocks)
        self._cur: ReplayAdc | None = None
        self._cur_t = (0, 0)  # first and last sample time of the current block
        self._carry: AdcSample | None = None  # the newest unfrozen sample before it
        #: the blocks after the current one, loaded (at least one while any is left)
        self._queue: deque[tuple[ReplayAdc, tuple[int, int]]] = deque()
        self._load()

    def _load(self) -> bool:
        """Append the stream's next non-empty block to the queue; False at its end."""
        while True:
            got = next(self._blocks, None)
            if got is None:
                return False
            t, values, frozen = got
            if len(t):
                self._queue.append((ReplayAdc(self.channels, t, values, frozen),
                                    (int(t[0]), int(t[-1]))))
                return True

    def read(self, now_ns: int) -> AdcSample | None:
        """The newest (unfrozen) sample taken at or before ``now_ns``, or None."""
        queue = self._queue
        while queue and queue[0][1][0] <= now_ns:
            if self._cur is not None:  # what the finished block leaves as the newest
                last = self._cur.read(self._cur_t[1])
                if last is not None:
                    self._carry = last
            self._cur, self._cur_t = queue.popleft()
            if not queue:
                self._load()
        if self._cur is None:
            return None
        if now_ns < self._cur_t[0]:
            raise ValueError(f"read at {now_ns} ns, before the current block "
                             f"({self._cur_t[0]} ns): reads go forward in time")
        got = self._cur.read(now_ns)
        return self._carry if got is None else got

    def next_sample_ns(self, after_ns: int) -> int | None:
        """The time of the first sample taken (not frozen) after ``after_ns``, or None;
        loads the blocks ahead that it must look into."""
        if self._cur is not None:
            got = self._cur.next_sample_ns(after_ns)
            if got is not None:
                return got
        i = 0
        while True:
            if i == len(self._queue) and not self._load():
                return None
            got = self._queue[i][0].next_sample_ns(after_ns)
            if got is not None:
                return got
            i += 1

    def _release(self) -> None:
        """Let go of the blocks in memory and close the stream (a generator's own
        ``close``: its ``finally`` runs now)."""
        if isinstance(self._blocks, Generator):
            self._blocks.close()
        self._blocks = iter(())
        self._cur, self._carry = None, None
        self._queue.clear()


__all__ = ["BlockReplayAdc", "ReplayAdc", "sample_times_ns"]
