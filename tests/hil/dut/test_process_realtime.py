"""What a process-mode run says of its real-time set-up: the bench's loop's SCHED_FIFO
as it was granted or refused (:func:`hil.dut.process.setup.realtime_priority`), the
program's as its own log says it (:func:`hil.checks.observed_cycle.program_realtime`),
never a request that was not made ("not requested") for either."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from hil.checks.observed_cycle import program_realtime
from hil.dut.process.setup import realtime_priority


def test_a_refused_priority_is_said_and_the_run_goes_on(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    with realtime_priority(20) as got:
        assert got == "SCHED_FIFO refused: [Errno 1] Operation not permitted"


def test_a_granted_priority_is_said_and_put_back_after(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[int, int]] = []
    monkeypatch.setattr(os, "sched_getscheduler", lambda _pid: os.SCHED_OTHER)
    monkeypatch.setattr(os, "sched_getparam", lambda _pid: os.sched_param(0))
    monkeypatch.setattr(os, "sched_setscheduler",
                        lambda _pid, policy, param: calls.append((policy, param.sched_priority)))
    with realtime_priority(20) as got:
        assert got == "priority 20" and calls == [(os.SCHED_FIFO, 20)]
    assert calls[-1] == (os.SCHED_OTHER, 0)


def test_the_program_s_own_line_is_quoted(tmp_path: Path) -> None:
    log = tmp_path / "controller.log"
    lines = [{"event": "startup", "step": "bus", "interface": "virtual"},
             {"event": "startup", "step": "realtime", "sched_fifo": "priority 30",
              "affinity": "not requested", "threads": "1 thread at 29", "mlockall": "locked"},
             {"event": "summary", "overruns": 0}]
    log.write_text("not json\n" + "\n".join(json.dumps(x) for x in lines) + "\n")
    assert program_realtime(log) == ("sched_fifo=priority 30; affinity=not requested; "
                                     "threads=1 thread at 29; mlockall=locked")


def test_a_log_without_the_line_says_it_is_not_known(tmp_path: Path) -> None:
    log = tmp_path / "controller.log"
    log.write_text(json.dumps({"event": "summary"}) + "\n")
    assert program_realtime(log).startswith("not known")
    assert program_realtime(tmp_path / "missing.log").startswith("not known")
