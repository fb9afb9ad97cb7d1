"""No test leaves a process behind: a pytest plugin (loaded by ``tests/conftest.py``).

At the start of a session (each pytest-xdist worker is a session of its own) the test
process becomes a *child subreaper* (Linux ``prctl(PR_SET_CHILD_SUBREAPER)``): a
process orphaned by a test (its parent ended before it) is reparented to the test
process instead of ``init``, so it stays in the test process's tree. At the end of
the session every descendant still alive is waited for (:data:`SETTLE_S`), then
killed and named in one error: its pid, command line and the test after which it (or
the ancestor it descends from) was first seen among the test process's children. Exempt: the interpreter's own helpers, which end
with it (:data:`INTERPRETER_HELPERS`), and what was already running when the session
began.
"""

from __future__ import annotations

import ctypes
import os
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

#: PR_SET_CHILD_SUBREAPER of <linux/prctl.h>
_PR_SET_CHILD_SUBREAPER = 36
#: how long (s) the descendants still running at the session's end get to exit on their
#: own (a fixture's SIGTERM just sent) before they count as left behind
#: (``QOLO_LEAK_SETTLE_S`` overrides it: tests/project/test_leak_check.py)
SETTLE_S = float(os.environ.get("QOLO_LEAK_SETTLE_S", "5"))
#: command-line fragments of processes the interpreter starts for itself and ends at exit
INTERPRETER_HELPERS = ("from multiprocessing.resource_tracker import main",
                       "from multiprocessing.forkserver import main")

#: pid -> the test after which it was first seen as a direct child of this process
_SEEN: dict[int, str] = {}


def become_subreaper() -> bool:
    """Make this process the subreaper of its descendants; False where not possible."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _alive(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _exempt(p: psutil.Process) -> bool:
    try:
        cmd = " ".join(p.cmdline())
    except psutil.Error:
        return True   # gone
    return any(h in cmd for h in INTERPRETER_HELPERS)


def running_descendants() -> list[psutil.Process]:
    """This process's live descendants (zombies and the interpreter's helpers left out)."""
    try:
        kids = psutil.Process().children(recursive=True)
    except psutil.Error:
        return []
    return [p for p in kids if _alive(p) and not _exempt(p)]


def direct_children() -> set[int]:
    """This process's children now (``/proc/self/task/*/children``: cheap, once a test)."""
    kids: set[int] = set()
    for f in Path("/proc/self/task").glob("*/children"):
        try:
            kids.update(int(x) for x in f.read_text().split())
        except OSError:
            continue
    return kids


def started_by(p: psutil.Process) -> str | None:
    """The test after which ``p``, or the nearest ancestor of it, was first seen as a child
    of this process."""
    try:
        line = [p, *p.parents()]
    except psutil.Error:
        line = [p]
    for q in line:
        if q.pid in _SEEN:
            return _SEEN[q.pid]
    return None


def describe(p: psutil.Process) -> str:
    """``pid N `command line`, left by TEST`` (or "started outside a test")."""
    try:
        cmd = " ".join(p.cmdline()) or p.name()
    except psutil.Error:
        return f"pid {p.pid} (gone)"
    if len(cmd) > 300:
        cmd = cmd[:297] + "..."
    test = started_by(p)
    return f"pid {p.pid} `{cmd}`, " + (f"left by {test}" if test else "started outside a test")


def leftovers(before: set[int], settle_s: float = SETTLE_S) -> list[str]:
    """The descendants started since ``before`` still alive after ``settle_s``: each is
    described, then killed (its own children too)."""
    current = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" ", 1)[0]
    for pid in direct_children():   # the last test's: its protocol has not ended yet
        _SEEN.setdefault(pid, current or "the last test")
    end_t = time.monotonic() + settle_s
    left = [p for p in running_descendants() if p.pid not in before]
    while left and time.monotonic() < end_t:
        time.sleep(0.1)
        left = [p for p in left if _alive(p)]
    lines = [describe(p) for p in left]
    for p in left:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(left, timeout=5)
    return lines


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None
                            ) -> Iterator[None]:
    """After each test (its teardown included): the children first seen then are its."""
    yield
    for pid in direct_children():
        _SEEN.setdefault(pid, item.nodeid)


@pytest.fixture(scope="session", autouse=True)
def no_process_left_behind() -> Iterator[None]:
    """Fails the session (an error at its last test's teardown) when a process started
    by its tests is still running at the end; the processes are killed."""
    become_subreaper()
    before = {p.pid for p in running_descendants()}
    yield
    lines = leftovers(before)
    if lines:
        pytest.fail(f"{len(lines)} process(es) left behind by the tests (killed now): "
                    + "; ".join(lines), pytrace=False)


__all__ = ["become_subreaper", "describe", "direct_children", "leftovers", "no_process_left_behind",
           "pytest_runtest_protocol", "running_descendants", "started_by"]
