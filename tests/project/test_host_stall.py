"""The host-stall witness (tests/support/host_stall.py): it sees a stop of its own
process as a stall, and a failed run is run once more only when it saw one."""

from __future__ import annotations

import os
import signal
import time

import pytest

from tests.support import host_stall
from tests.support.host_stall import HostStalled, StallReport, StallWitness, rerun_if_stalled


@pytest.mark.wallclock
def test_the_witness_sees_a_stop_of_its_process_as_a_stall() -> None:
    """A stalled machine, as the witness sees one: it does not run for a while (here it
    is stopped by SIGSTOP for 80 ms), then its next wake-up comes that much late."""
    w = StallWitness().start()
    time.sleep(0.05)
    os.kill(w.pid, signal.SIGSTOP)
    time.sleep(0.08)
    os.kill(w.pid, signal.SIGCONT)
    time.sleep(0.05)
    report = w.stop()
    assert report.wakeups > 10
    assert any(gap >= 0.07 for _, gap in report.stalls), report
    assert report.max_gap_s >= 0.07
    assert "the host stalled" in report.summary()


def _fake_witness(monkeypatch: pytest.MonkeyPatch, stalls: list[tuple[float, float]]) -> None:
    class Fake:
        def start(self) -> Fake:
            return self

        def stop(self) -> StallReport:
            return StallReport(True, 100, max((g for _, g in stalls), default=0.001),
                               tuple(stalls))

    monkeypatch.setattr(host_stall, "StallWitness", Fake)


@pytest.mark.parametrize(("ok_first", "stalled", "runs", "warned"), [
    (True, False, [0], False),    # passed: taken
    (True, True, [0], False),     # passed despite a stall: taken
    (False, False, [0], False),   # failed without a stall: the program's failure stands
    (False, True, [0, 1], True),  # failed during a stall: run once more, that one stands
])
def test_a_failed_run_is_rerun_once_only_when_the_host_stalled(
        monkeypatch: pytest.MonkeyPatch, ok_first: bool, stalled: bool, runs: list[int],
        warned: bool) -> None:
    _fake_witness(monkeypatch, [(1.0, 0.1)] if stalled else [])
    done: list[int] = []

    def attempt(n: int) -> tuple[int, bool]:
        done.append(n)
        return n, ok_first if n == 0 else False   # the rerun fails too: its result stands

    if warned:
        with pytest.warns(HostStalled, match=r"the host stalled 1 time\(s\) \(100 ms"):
            got = rerun_if_stalled(attempt, lambda r: r[1], "a run")
    else:
        got = rerun_if_stalled(attempt, lambda r: r[1], "a run")
    assert done == runs
    assert got == (runs[-1], ok_first if runs == [0] else False)
