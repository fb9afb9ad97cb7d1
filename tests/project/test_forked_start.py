"""``tests/support/forked.py``: a command's ``main()`` in a forked child behaves as the
command started as a program of its own would, as far as the SocketCAN lane's tests see
it (its output, exit status, signals, process group), and carries nothing of pytest's
over (signal handlers, logging handlers, warning filters, exit handlers, argv)."""

from __future__ import annotations

import atexit
import faulthandler
import json
import logging
import os
import select
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from hil.cli.main import main as hil_main
from tests.support import forked
from tests.support.processes import end

pytestmark = pytest.mark.wallclock

WAIT_S = 30.0   # generous: a fork starts in milliseconds


def _exit_with(code: object) -> int:
    raise SystemExit(code)


def _fail(argv: list[str]) -> int:
    raise RuntimeError("boom " + " ".join(argv))


def _report(argv: list[str]) -> int:
    """What the child's interpreter state looks like, as one JSON line."""
    print(json.dumps({
        "argv": sys.argv,
        "sigint_default": signal.getsignal(signal.SIGINT) is signal.default_int_handler,
        "sigterm": int(signal.getsignal(signal.SIGTERM)),   # SIG_DFL is 0
        "sigpipe_ignored": signal.getsignal(signal.SIGPIPE) == signal.SIG_IGN,
        "root_handlers": len(logging.getLogger().handlers),
        "filters": [(f[0], f[2].__name__, getattr(f[3], "pattern", f[3]))
                    for f in warnings.filters],
        "pgid_is_pid": os.getpgid(0) == os.getpid(),
    }), flush=True)
    return 7


def _sleep_then_print(argv: list[str]) -> int:
    try:   # "up" inside: a SIGINT right after it is still this handler's
        print("up", flush=True)
        time.sleep(60)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        return 130
    return 0


def test_output_exit_status_and_a_new_interpreters_state(tmp_path: Path) -> None:
    marker = tmp_path / "parent_atexit_ran_in_the_child"
    parent = os.getpid()

    def mark() -> None:   # an exit handler of this process's: it must not run in the child
        if os.getpid() != parent:
            marker.touch()

    atexit.register(mark)
    handler = logging.NullHandler()
    logging.getLogger().addHandler(handler)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            p = forked.start(_report, ["a", "b"], argv0="cmd", cwd=tmp_path)
            assert p.stdout is not None
            state = json.loads(p.stdout.readline())
        assert p.wait(WAIT_S) == 7
    finally:
        atexit.unregister(mark)
        logging.getLogger().removeHandler(handler)
    assert not marker.exists()
    fresh = subprocess.run(   # a new interpreter's filters, as the forked child must have
        [sys.executable, "-c", ("import json, warnings; print(json.dumps([(f[0], "
                                "f[2].__name__, getattr(f[3], 'pattern', f[3])) "
                                "for f in warnings.filters]))")],
        capture_output=True, text=True, check=True, timeout=WAIT_S,
        env={k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"})
    assert state == {"argv": ["cmd", "a", "b"], "sigint_default": True, "sigterm": 0,
                     "sigpipe_ignored": True, "root_handlers": 0,
                     "filters": json.loads(fresh.stdout), "pgid_is_pid": True}


def test_a_fork_under_pytests_hang_timer_runs() -> None:
    """The lane's pytest runs with faulthandler_timeout: a watchdog thread the child does
    not have (cancelling its timer there waited for it forever)."""
    faulthandler.dump_traceback_later(600)
    try:
        assert forked.start(lambda a: 0, [], argv0="x").wait(WAIT_S) == 0
    finally:
        faulthandler.cancel_dump_traceback_later()


def test_system_exit_and_an_uncaught_error(tmp_path: Path) -> None:
    assert forked.start(lambda a: _exit_with(3), [], argv0="x").wait(WAIT_S) == 3
    assert forked.start(lambda a: _exit_with(None), [], argv0="x").wait(WAIT_S) == 0
    err = (tmp_path / "err.txt").open("w")
    p = forked.start(_fail, ["now"], argv0="x", stderr=err)
    assert p.wait(WAIT_S) == 1
    err.close()
    text = (tmp_path / "err.txt").read_text()
    assert "Traceback" in text and "RuntimeError: boom now" in text


def test_signals_reach_the_child_and_end_ends_its_group() -> None:
    p = forked.start(_sleep_then_print, [], argv0="x")
    assert p.stdout is not None and p.stdout.readline() == "up\n"
    p.send_signal(signal.SIGINT)
    assert p.wait(WAIT_S) == 130
    assert p.stdout.readline() == "interrupted\n"
    q = forked.start(_sleep_then_print, [], argv0="x")
    assert q.stdout is not None and q.stdout.readline() == "up\n"
    assert q.poll() is None
    with pytest.raises(Exception, match="timed out"):
        q.wait(0.05)
    assert end(q, signal.SIGTERM) == -signal.SIGTERM
    with pytest.raises(ProcessLookupError):
        os.killpg(q.pid, 0)


def test_the_child_holds_none_of_the_tests_descriptors() -> None:
    """A pipe's write end open here when the child is made: closed here, its reader sees
    the end of file at once, not when the child ends (as with Popen's close_fds)."""
    r, w = os.pipe()
    p = forked.start(_sleep_then_print, [], argv0="x")
    try:
        assert p.stdout is not None and p.stdout.readline() == "up\n"
        os.close(w)
        # readable at once, and at its end (while the child held w it would not be)
        assert select.select([r], [], [], 5.0)[0] == [r], "the child holds the write end"
        assert os.read(r, 1) == b""
    finally:
        os.close(r)
        end(p, signal.SIGKILL)


def test_a_hil_command_runs_as_it_does_from_the_shell() -> None:
    forked.preload(["hil.cli.drive_sim"])
    p = forked.start(hil_main, ["drive-sim", "--help"], argv0="hil")
    assert p.stdout is not None
    assert p.stdout.read().startswith("usage: hil drive-sim")
    assert p.wait(WAIT_S) == 0
    bad = forked.start(hil_main, ["drive-sim", "--vehicle", "nosuch"], argv0="hil")
    assert bad.wait(WAIT_S) == 2
