"""A command's ``main()`` in a child made by ``os.fork()`` of the test process: its own
process (pid, process group, signals, exit status, stdout and stderr), without a new
interpreter's start-up.

For the SocketCAN VM lane (``tests/socketcan/test_vm_socketcan.py``): under qemu's software
emulation a Python start costs 10-45 s, most of it importing (numpy, python-can, pydantic,
the project), and the lane's tests start a dozen ``hil`` processes. The test process has
imported those modules once (:func:`preload`); a fork shares them. Everything after the
start is the command's own code in its own process: its sockets, its threads, its signal
handlers, its real-time policy, its exit. The host's tests run the same commands as
programs of their own (``python -m hil.cli.main ...``), so the start through a new
interpreter stays covered there.

What a fork would otherwise carry over from pytest is put back to what a new interpreter
has: standard streams on the child's own descriptors (new objects: another thread of the
test may have held the old ones' locks at the fork) and no other descriptor of the test's, every signal's default disposition
(SIGINT raising KeyboardInterrupt, SIGPIPE ignored, as Python sets them), no
``faulthandler`` handlers (pytest's hang timer stays behind, inert: its thread is not
forked), the interpreter's warning filters, no logging handlers, no exit handlers of the
test process's, ``sys.argv``. :class:`Forked` answers what
:mod:`tests.support.processes` asks of a ``subprocess.Popen`` (``pid``, ``poll``,
``wait``, ``send_signal``, ``kill``, ``returncode``), so :func:`~tests.support.processes.end`
ends its group the same way.
"""

from __future__ import annotations

import atexit
import contextlib
import faulthandler
import importlib
import io
import logging
import os
import signal
import subprocess
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from typing import IO

from tests.support import processes

#: the warning filters a new interpreter starts with (Python's documented default filter
#: list, without -W options): pytest's own are in place whenever this runs
DEFAULT_FILTERS = [("default", None, DeprecationWarning, "__main__", 0),
                   ("ignore", None, DeprecationWarning, None, 0),
                   ("ignore", None, PendingDeprecationWarning, None, 0),
                   ("ignore", None, ImportWarning, None, 0),
                   ("ignore", None, ResourceWarning, None, 0)]
#: how often (s) :meth:`Forked.wait` looks for the child's exit
_POLL_S = 0.02


def preload(modules: Sequence[str]) -> None:
    """Import ``modules`` here, once, so that every forked child has them."""
    for name in modules:
        importlib.import_module(name)


def _reset_child(stdin_fd: int, stdout_fd: int, stderr_fd: int, argv0: str,
                 argv: Sequence[str]) -> None:
    """In the child, right after the fork: what a new interpreter would have."""
    os.setsid()   # a process group of its own, as processes.start gives a Popen
    for fd, target in ((stdin_fd, 0), (stdout_fd, 1), (stderr_fd, 2)):
        if fd != target:
            os.dup2(fd, target)
    # none of the test's other descriptors, as Popen's close_fds: a pipe's write end kept
    # here would hold back its reader's end of file, a socket would stay open
    os.closerange(3, os.sysconf("SC_OPEN_MAX"))
    for sig in signal.valid_signals():
        with contextlib.suppress(OSError, ValueError, RuntimeError):
            signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGPIPE, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_SETMASK, set())
    # not faulthandler.cancel_dump_traceback_later(): it waits for the parent's watchdog
    # thread (pytest's faulthandler_timeout), which the child does not have, forever; its
    # timer is inert here (the lock it would fire on is held by that absent thread)
    faulthandler.disable()
    sys.stdin = io.TextIOWrapper(io.FileIO(0, "r", closefd=False))
    sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), write_through=False)
    sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), line_buffering=True,
                                  errors="backslashreplace")
    sys.__stdin__, sys.__stdout__, sys.__stderr__ = sys.stdin, sys.stdout, sys.stderr
    warnings.filters[:] = DEFAULT_FILTERS
    warnings._filters_mutated()  # type: ignore[attr-defined]
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.setLevel(logging.WARNING)
    atexit._clear()  # the test process's exit handlers are not the command's
    sys.argv = [argv0, *argv]


def _child(main: Callable[[list[str]], int | None], argv: Sequence[str]) -> int:
    """Run ``main(argv)`` as ``python -m`` would, and give the exit status."""
    code: object
    try:
        code = main(list(argv))
    except SystemExit as stop:
        code = stop.code
    except KeyboardInterrupt:
        code = 128 + signal.SIGINT
    except BaseException:   # noqa: BLE001 - an uncaught error: its traceback, as Python prints
        traceback.print_exc()
        code = 1
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    with contextlib.suppress(Exception):
        atexit._run_exitfuncs()   # what the command registered
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    return code & 0xFF


class Forked:
    """A child running ``main(argv)``, made by :func:`start`; ``stdout`` is the read end of
    its standard output (text) when it was asked for."""

    def __init__(self, pid: int, args: list[str], stdout: IO[str] | None) -> None:
        self.pid = pid
        self.args = args
        self.stdout = stdout
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            with contextlib.suppress(ChildProcessError):
                pid, status = os.waitpid(self.pid, os.WNOHANG)
                if pid == self.pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() >= end:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            time.sleep(_POLL_S)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def start(main: Callable[[list[str]], int | None], argv: Sequence[str], *, argv0: str,
          stdout_pipe: bool = True, stderr: IO[str] | None = None,
          cwd: str | os.PathLike[str] | None = None) -> Forked:
    """Fork, and in the child run ``main(argv)`` with ``sys.argv = [argv0, *argv]``,
    stdin from ``/dev/null``, stdout to a pipe (``Forked.stdout``) or this process's,
    stderr to ``stderr`` (a file) or this process's. The child is in a process group of
    its own, known to :func:`tests.support.processes.end`."""
    for stream in (sys.stdout, sys.stderr):   # nothing of ours is written twice
        with contextlib.suppress(Exception):
            stream.flush()
    r, w = os.pipe() if stdout_pipe else (-1, -1)
    null = os.open(os.devnull, os.O_RDONLY)
    err_fd = stderr.fileno() if stderr is not None else 2
    out_fd = w if stdout_pipe else 1
    pid = os.fork()
    if pid == 0:   # the child: never returns
        code = 1
        try:
            if r >= 0:
                os.close(r)
            if cwd is not None:
                os.chdir(cwd)
            _reset_child(null, out_fd, err_fd, argv0, argv)
            code = _child(main, argv)
        except BaseException:   # noqa: BLE001 - the child's own set-up failed: say how
            with contextlib.suppress(Exception):
                traceback.print_exc()
        finally:
            os._exit(code)
    os.close(null)
    out = None
    if stdout_pipe:
        os.close(w)
        out = os.fdopen(r, "r")
    processes.adopt(pid)
    return Forked(pid, [argv0, *argv], out)


__all__ = ["Forked", "preload", "start"]
