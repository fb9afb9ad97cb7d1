"""Child processes of a test, ended with everything they started.

A test's program or simulator can start processes of its own (``hil bench --dut
process`` starts ``qolo-controller``, ``--live`` a trace writer, the ``rerun``
command is a Python wrapper that runs the real viewer binary as its child): ending
only the process the test started leaves those running, orphaned. :func:`start`
puts each child in a process group of its own (``start_new_session``) and
:func:`end` signals the whole group, waits a bounded time and then kills it.
``tests/support/leak_check.py`` checks at the end of the session that nothing is
left.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

#: how long (s) a group has to exit after the polite signal before it is killed
GRACE_S = 20.0
#: how long (s) to wait for a killed group to be gone
KILL_WAIT_S = 10.0
#: pids of the children :func:`start` put in a group of their own (their pgid)
_GROUP_LEADERS: set[int] = set()


def start(args: Sequence[str], **popen: Any) -> subprocess.Popen[Any]:
    """``subprocess.Popen(args, **popen)`` in a new session (its own process group), so
    :func:`end` reaches the children it starts too."""
    popen.setdefault("start_new_session", True)
    proc = subprocess.Popen(list(args), **popen)
    if popen["start_new_session"]:
        _GROUP_LEADERS.add(proc.pid)
    return proc


def adopt(pid: int) -> None:
    """Count ``pid`` (the leader of a process group of its own, made some other way than
    :func:`start`: ``tests/support/forked.py``) among the groups :func:`end` signals."""
    _GROUP_LEADERS.add(pid)


def _signal(proc: subprocess.Popen[Any], sig: int, group: bool) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        if group:
            os.killpg(proc.pid, sig)
        elif proc.poll() is None:
            proc.send_signal(sig)


def _group_alive(pgid: int) -> bool:
    """Whether a live process is left in group ``pgid``. Its exited members that became
    this process's children (orphans reparented to the session's subreaper,
    ``tests/support/leak_check.py``) are reaped on the way: no Popen waits for them (the
    leader, ``pgid`` itself, is left to its Popen)."""
    alive = False
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue   # gone meanwhile
        # pid (comm) state ppid pgrp ...: comm may hold spaces and parentheses
        state, ppid, pgrp = text[text.rindex(")") + 2:].split()[:3]
        if int(pgrp) != pgid:
            continue
        if state in ("Z", "X"):
            if int(ppid) == os.getpid() and int(stat.parent.name) != pgid:
                with contextlib.suppress(ChildProcessError):
                    os.waitpid(int(stat.parent.name), os.WNOHANG)
            continue
        alive = True
    return alive


def end(proc: subprocess.Popen[Any], sig: int = signal.SIGTERM,
        grace_s: float = GRACE_S) -> int | None:
    """End ``proc`` and its process group: ``sig`` to the group, up to ``grace_s`` s for the
    leader to exit, then SIGKILL to the group (whatever is left of it, the leader's
    children too). Safe on a process that has already exited. Returns the leader's exit
    code (None only if even SIGKILL did not end it within :data:`KILL_WAIT_S`)."""
    group = proc.pid in _GROUP_LEADERS   # else a plain child: only it can be signalled
    if proc.poll() is None:
        _signal(proc, sig, group)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(grace_s)
    if group and _group_alive(proc.pid):   # the leader's children may outlive it
        _signal(proc, signal.SIGKILL, group)
        end_t = time.monotonic() + KILL_WAIT_S
        while _group_alive(proc.pid) and time.monotonic() < end_t:
            time.sleep(0.02)
    if proc.poll() is None:
        proc.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(KILL_WAIT_S)
    _GROUP_LEADERS.discard(proc.pid)
    return proc.returncode


@contextlib.contextmanager
def started(args: Sequence[str], sig: int = signal.SIGTERM, **popen: Any
            ) -> Iterator[subprocess.Popen[Any]]:
    """:func:`start` as a context manager that :func:`end`\\ s the group on exit."""
    proc = start(args, **popen)
    try:
        yield proc
    finally:
        end(proc, sig)


def run(args: Sequence[str], timeout_s: float, **popen: Any) -> subprocess.CompletedProcess[Any]:
    """``subprocess.run(args, timeout=timeout_s, capture_output=True, **popen)`` for a
    command that starts processes of its own: in its own group, which is ended when the
    command exits or times out (``subprocess.run`` kills only the command, and its
    children are orphaned). Raises ``subprocess.TimeoutExpired`` after ending the group."""
    popen.setdefault("stdout", subprocess.PIPE)
    popen.setdefault("stderr", subprocess.PIPE)
    proc = start(args, **popen)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        end(proc, signal.SIGKILL)
        raise
    finally:
        end(proc, signal.SIGKILL)   # whatever is left of the group once the command ended
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def make_realtime(pid: int, priority: int) -> bool:
    """SCHED_FIFO at ``priority`` for process ``pid`` (its main thread, and the threads it
    starts after this), where the machine permits it (root, CAP_SYS_NICE); False where
    not. A simulator or a feeder loop starved by other load for longer than a drive's
    watchdog makes the product's check trip correctly: the test has to give it the CPU
    the check assumes, not widen the check."""
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return False
    return True


@contextlib.contextmanager
def realtime_here(priority: int) -> Iterator[bool]:
    """This thread at SCHED_FIFO ``priority`` for the duration (where permitted; yields
    whether it is), then back to its policy before. For a test's own loop that feeds
    a real-time peer (a loop that sleeps between its steps: FIFO never hogs a CPU)."""
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
    except (OSError, AttributeError):
        yield False
        return
    granted = make_realtime(0, priority)
    try:
        yield granted
    finally:
        if granted:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, old[0], old[1])


def rerun_binary() -> str:
    """The Rerun viewer binary itself. The ``rerun`` command on ``PATH`` is a Python wrapper
    (``rerun_cli``) that runs this binary as its child: terminating the wrapper leaves
    the viewer running, orphaned."""
    import rerun_cli

    exe = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform == "win32" else "rerun")
    return str(exe)



@pytest.fixture
def procs() -> Iterator[list[subprocess.Popen[str]]]:
    """A fixture: the processes a test appends to this list are ended, each with what it
    started (SIGKILL to it and its group), when the test ends, whatever happens."""
    started: list[subprocess.Popen[str]] = []
    yield started
    for p in started:
        end(p, signal.SIGKILL)


__all__ = ["GRACE_S", "adopt", "end", "make_realtime", "procs", "realtime_here", "rerun_binary", "run", "start",
           "started"]
