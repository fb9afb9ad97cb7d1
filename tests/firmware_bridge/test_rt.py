"""firmware_bridge/rt.py: the threads a program started before it took its real-time
priority (the ADS1256 scan thread) are put just below its loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

#: in a process of its own (the test's own threads stay as they are): a thread born at
#: normal priority, then threads_realtime(7) from the main thread
CHILD = """
import json, os, threading
from firmware_bridge.rt import threads_realtime
stop, up, tid = threading.Event(), threading.Event(), []
def scan():
    tid.append(threading.get_native_id()); up.set(); stop.wait(10)
t = threading.Thread(target=scan, daemon=True); t.start(); up.wait(5)
before = os.sched_getscheduler(tid[0])
said = threads_realtime(7)
out = {"before": before, "said": said, "after": os.sched_getscheduler(tid[0]),
       "prio": os.sched_getparam(tid[0]).sched_priority, "me": os.sched_getscheduler(0),
       "again": threads_realtime(7)}
os.sched_setscheduler(tid[0], os.SCHED_FIFO, os.sched_param(3))   # as if inherited, lower
out["raised"] = threads_realtime(7)
out["prio_raised"] = os.sched_getparam(tid[0]).sched_priority
out["higher_kept"] = threads_realtime(5)
stop.set(); t.join(5)
print(json.dumps(out))
"""


def _fifo_permitted() -> bool:
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (OSError, AttributeError):
        return False
    os.sched_setscheduler(0, old[0], old[1])
    return True


@pytest.mark.skipif(not _fifo_permitted(), reason="SCHED_FIFO not permitted here")
def test_threads_started_before_get_the_priority_below_the_loop_and_the_caller_does_not() -> None:
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                       timeout=60, check=True)
    out = json.loads(r.stdout)
    # born with this test's policy (SCHED_OTHER, or SCHED_IDLE in scripts/test's
    # parallel pass, which runs at idle priority), not real-time
    born = os.sched_getscheduler(0)
    assert born in (os.SCHED_OTHER, os.SCHED_IDLE, os.SCHED_BATCH)
    assert out["before"] == born
    assert out["said"] == "1 at priority 7", out
    assert out["after"] == os.SCHED_FIFO and out["prio"] == 7
    assert out["me"] == born                      # the caller's own policy untouched
    assert out["again"] == "0 at priority 7"      # once is enough
    # born real-time at a lower priority (inherited from the program's parent): raised
    assert out["raised"] == "1 at priority 7" and out["prio_raised"] == 7
    assert out["higher_kept"] == "0 at priority 5"   # a thread above it is left alone
