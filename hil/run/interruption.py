"""Interruptions of a run: SIGINT and SIGTERM alike, workers that die with their
parent, and the result of a scenario that did not finish.

A run is OK only when every scenario of it ran and met its verdict, so a
scenario stopped by a signal (or by an aborted bench session) is reported as
``interrupted``, and so is every scenario that never started: report.json and
junit.xml list them all, and the summary says NOT OK.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Protocol

from hil.outputs.report import ScenarioResult

#: the signals a run treats as "stop, write what was recorded, report"
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: the exit code of a command stopped by one of them (the shell's 128 + SIGINT)
EXIT_INTERRUPTED = 130
#: prctl(2) option: the signal this process gets when its parent dies (Linux)
_PR_SET_PDEATHSIG = 1


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived; ``signame`` says which (``SIGINT``, ``SIGTERM``)."""

    def __init__(self, signame: str = "SIGINT") -> None:
        super().__init__(signame)
        self.signame = signame


def signal_name(exc: BaseException) -> str:
    """The signal behind a KeyboardInterrupt (a plain one is Ctrl-C: SIGINT)."""
    return exc.signame if isinstance(exc, Interrupted) else "SIGINT"


def exit_code(signame: str) -> int:
    """128 + the signal number (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + int(signal.Signals[signame])


class _StopState:
    """The scheduler of the scenario now running (if any) and a pending stop request."""

    def __init__(self) -> None:
        self.scheduler: _Stoppable | None = None
        self.signame: str | None = None


class _Stoppable(Protocol):
    def stop(self) -> None: ...


_STATE = _StopState()


def handle_stop_signal(signum: int, frame: FrameType | None) -> None:
    """The handler of SIGINT/SIGTERM. While a scenario's scheduler runs, the first
    signal only asks it to stop after the task in progress (a cooperative stop: no
    exception lands inside a bus or log write, so the outputs close cleanly) and
    :func:`stopping` raises :class:`Interrupted` after them; otherwise, or at a
    second signal, it raises :class:`Interrupted` at once."""
    name = signal.Signals(signum).name
    if _STATE.scheduler is not None and _STATE.signame is None:
        _STATE.signame = name
        _STATE.scheduler.stop()
        return
    raise Interrupted(name)


@contextlib.contextmanager
def stopping(scheduler: _Stoppable) -> Iterator[None]:
    """Run a scheduler inside this: a stop signal stops it cooperatively (see
    :func:`handle_stop_signal`); call :func:`raise_if_stopped` after the outputs."""
    prev = _STATE.scheduler
    _STATE.scheduler = scheduler
    try:
        yield
    finally:
        _STATE.scheduler = prev


def stop_requested() -> str | None:
    """The signal that stopped the scheduler cooperatively, if one did."""
    return _STATE.signame


def raise_if_stopped() -> None:
    """Raise :class:`Interrupted` for a cooperative stop (and clear the request).

    Raises:
        Interrupted: a stop signal arrived while the scheduler ran.
    """
    name, _STATE.signame = _STATE.signame, None
    if name is not None:
        raise Interrupted(name)


@contextlib.contextmanager
def stop_signals_interrupt() -> Iterator[None]:
    """While inside, SIGINT and SIGTERM are handled alike by :func:`handle_stop_signal`
    (so SIGTERM writes the report, the signals so far and the trace footer like
    Ctrl-C does)."""
    old = {s: signal.signal(s, handle_stop_signal) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def die_with_parent(parent_pid: int) -> None:
    """In a worker process: get SIGTERM when the parent dies (Linux ``prctl``), and
    stop at once if it is already gone. Elsewhere a no-op beyond the check.

    Raises:
        Interrupted: the parent is no longer ``parent_pid``.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:
        raise Interrupted("SIGTERM")


def interrupted_result(name: str, file: str | Path, expected_verdict: str, why: str,
                       out_dir: Path | None = None) -> ScenarioResult:
    """The result of a scenario that did not finish (``why`` says what stopped it);
    ``out_dir``: its folder, whose partial signals.csv / trace.rrd are listed."""
    outputs: dict[str, str] = {}
    if out_dir is not None:
        for key, fname in (("signals", "signals.csv"), ("trace", "trace.rrd")):
            if (out_dir / fname).exists():
                outputs[key] = str(out_dir / fname)
    return ScenarioResult(name=name, file=str(file), verdict="interrupted",
                          expected_verdict=expected_verdict,  # type: ignore[arg-type]
                          error=why, outputs=outputs)


__all__ = ["EXIT_INTERRUPTED", "STOP_SIGNALS", "Interrupted", "die_with_parent", "exit_code", "handle_stop_signal",
           "interrupted_result", "raise_if_stopped", "signal_name", "stop_requested",
           "stop_signals_interrupt", "stopping"]
