"""A witness of the host's stalls, and one rerun of a real-time run that a stall hit.

A real-time test judges a program against the wall clock. On these virtual machines the
whole machine sometimes stops for tens of milliseconds: a fresh-clone CI run saw a
program at SCHED_FIFO send a tick's second command 100 ms after its first, on a quiet
host. No priority prevents that, and a run it hit says nothing about the program.

:class:`StallWitness` tells such a stall apart from a program that was late on its own:
a process of its own at the top SCHED_FIFO priority (:data:`WITNESS_PRIORITY`, above the
program's and the bench's), waking every :data:`WAKE_S` and recording each gap of at
least :data:`STALL_S` between two wake-ups. Nothing the tests start can delay it (they
all run below it); only the kernel or the machine under it can. Its gaps are on
``time.monotonic()``, the clock of this process too.

:func:`rerun_if_stalled` runs an attempt with a witness; when the attempt's result is not
acceptable and the witness saw a stall, it says so (a :class:`HostStalled` warning, in
pytest's warnings summary) and runs the attempt once more, whose result stands as it is:
no check is relaxed, the second run must pass on its own, and a program that fails
without a stall (or twice) fails.
"""

from __future__ import annotations

import contextlib
import json
import select
import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TypeVar

from tests.support import processes

#: the witness's SCHED_FIFO priority: above every real-time process the tests start
#: (the bench's 20, the program's 30: hil/dut/process/setup.py)
WITNESS_PRIORITY = 90
#: how often (s) the witness wakes
WAKE_S = 0.001
#: the gap (s) between two wake-ups that counts as a stall of the host: more than process
#: mode's delivery tolerance (observation.delivery_tolerance_s, 4 ms: a stall longer than
#: it can fail a check that allows for it), and above the wake-up lateness measured here
#: at SCHED_FIFO (quiet: 2.1 ms in 5 s, 2.9 ms in 10 s; docs/development.md). A
#: fresh-clone CI's process run through the DAC chain failed stop.fault by 1.4 ms with
#: the witness's largest gap 8.2 ms (10 ms then)
STALL_S = 0.005
#: how long (s) the witness has to start, and to report once asked to stop
REPLY_S = 10.0

#: the witness: SCHED_FIFO where permitted, then wake-ups until stdin closes, then one
#: JSON line on stdout: {"realtime": bool, "wakeups": n, "max_gap_s": s,
#: "stalls": [[t_start, gap_s], ...]} (times on time.monotonic())
_WITNESS = r"""
import json, os, select, sys, time
wake_s, stall_s, prio = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    rt = True
except (OSError, AttributeError):
    rt = False
print("up", flush=True)
stalls, n, worst = [], 0, 0.0
prev = time.monotonic()
while True:
    ready, _, _ = select.select([sys.stdin], [], [], wake_s)
    now = time.monotonic()
    gap = now - prev
    if gap >= stall_s:
        stalls.append([prev, gap])
    worst = max(worst, gap)
    n += 1
    prev = now
    if ready:
        break
print(json.dumps({"realtime": rt, "wakeups": n, "max_gap_s": worst, "stalls": stalls[:1000]}),
      flush=True)
"""


class HostStalled(UserWarning):
    """A real-time run was hit by a stall of the host and run once more."""


@dataclass(frozen=True)
class StallReport:
    """What a witness saw: whether it ran at SCHED_FIFO, its wake-ups, its largest gap
    (s), and each stall as (start on ``time.monotonic()``, gap s)."""

    realtime: bool
    wakeups: int
    max_gap_s: float
    stalls: tuple[tuple[float, float], ...]

    def summary(self) -> str:
        """One line: the stalls, or that there was none."""
        if not self.stalls:
            return f"no stall of {STALL_S * 1e3:g} ms or more (largest gap {self.max_gap_s * 1e3:.1f} ms)"
        gaps = ", ".join(f"{g * 1e3:.0f} ms" for _, g in self.stalls[:5])
        more = f" and {len(self.stalls) - 5} more" if len(self.stalls) > 5 else ""
        prio = f"SCHED_FIFO {WITNESS_PRIORITY}" if self.realtime else "normal priority"
        return f"the host stalled {len(self.stalls)} time(s) ({gaps}{more}; witness at {prio})"


class StallWitness:
    """The witness process, from :meth:`start` to :meth:`stop` (which gives its report)."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[str] | None = None

    def start(self) -> StallWitness:
        self._proc = processes.start(
            [sys.executable, "-c", _WITNESS, str(WAKE_S), str(STALL_S), str(WITNESS_PRIORITY)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self._proc.stdout is not None
        line = _read_line(self._proc, REPLY_S)
        if line.strip() != "up":
            processes.end(self._proc)
            raise RuntimeError(f"the stall witness did not start: {line!r}")
        return self

    def stop(self) -> StallReport:
        proc = self._proc
        if proc is None:
            raise RuntimeError("the stall witness was not started")
        self._proc = None
        try:
            out, _ = proc.communicate(input="", timeout=REPLY_S)
        finally:
            processes.end(proc)
        d = json.loads(out.strip().splitlines()[-1])
        return StallReport(bool(d["realtime"]), int(d["wakeups"]), float(d["max_gap_s"]),
                           tuple((float(t), float(g)) for t, g in d["stalls"]))

    @property
    def pid(self) -> int:
        if self._proc is None:
            raise RuntimeError("the stall witness was not started")
        return self._proc.pid


def _read_line(proc: subprocess.Popen[str], timeout_s: float) -> str:
    """The child's first line of stdout, or "" when it gives none in ``timeout_s``."""
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    return proc.stdout.readline() if ready else ""


@contextlib.contextmanager
def witnessed() -> Iterator[list[StallReport]]:
    """A witness for the duration; the list holds its report after the block."""
    reports: list[StallReport] = []
    w = StallWitness().start()
    try:
        yield reports
    finally:
        reports.append(w.stop())


T = TypeVar("T")


def rerun_if_stalled(attempt: Callable[[int], T], acceptable: Callable[[T], bool],
                     what: str) -> T:
    """``attempt(0)`` with a witness. Its result if ``acceptable``, or if the witness saw
    no stall (then the witness's largest gap is printed to stderr, in the failing test's
    report); else a :class:`HostStalled` warning naming ``what`` and the stalls, and
    ``attempt(1)``'s result, whatever it is (the caller's assertions judge it)."""
    with witnessed() as seen:
        first = attempt(0)
    if acceptable(first):
        return first
    if not seen[0].stalls:   # the failure stands; what the witness saw, for its report
        print(f"{what}: failed with {seen[0].summary()}", file=sys.stderr)
        return first
    warnings.warn(HostStalled(f"{what}: {seen[0].summary()} during the run, which failed; "
                              "run once more, and that run is judged"), stacklevel=2)
    return attempt(1)


__all__ = ["STALL_S", "HostStalled", "StallReport", "StallWitness", "rerun_if_stalled",
           "witnessed"]
