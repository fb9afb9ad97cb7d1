"""Executors: where the scenarios of a suite, a campaign or a sweep run.

One seam (:class:`Executor`), three backends:

- :class:`InlineExecutor`: in this process, one after the other (``-j 1``);
- :class:`ProcessExecutor`: ``jobs`` worker processes of our own on this host
  (``-j N``), fed from one task queue;
- ``RayExecutor`` (:mod:`hil.run.executor_ray`, the optional ``qolo-hil[cluster]``
  extra): Ray tasks on an embedded local instance or on a cluster, chosen by name
  (:mod:`hil.run.executor_choice`).

Every backend runs :class:`Task` s with the same :class:`~hil.run.runner.RunOptions`
through :func:`~hil.run.runner.run_scenario_file` and hands back the results in
task order whatever order they finished in, so reports do not depend on the
executor. Ctrl-C stops the outstanding work, the running scenarios write what
they recorded, and :class:`ExecOutcome` holds what finished with
``interrupted`` set.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import sys
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Required, Self, TypedDict

from firmware_bridge.errors import ConfigError
from hil.outputs.report import ScenarioResult
from hil.run.interruption import (
    die_with_parent,
    handle_stop_signal,
    interrupted_result,
    signal_name,
)
from hil.run.runner import RunOptions, run_scenario_file

#: how often the parent looks for dead workers, and how long it waits for one to stop, s
_POLL_S = 0.5
_JOIN_S = 30.0
#: executor names the command line accepts
#: what to tell a user who asks for Ray without it

Progress = Callable[[int, int, ScenarioResult], None]


@dataclass(frozen=True)
class Task:
    """One scenario run: its file and the folder its outputs go to."""

    index: int
    path: Path
    out_dir: Path


@dataclass
class ExecOutcome:
    """What came back: results in task order (those that finished, and an
    ``interrupted`` one for a scenario a stop signal cut short), whether the run
    was interrupted (a stop signal, or workers lost) before every task finished,
    and the signal that stopped it (``SIGKILL`` when workers were killed)."""

    results: list[ScenarioResult] = field(default_factory=list)
    interrupted: bool = False
    signame: str | None = None


class ExecutorInfo(TypedDict, total=False):
    """What report.json's ``meta`` records about the executor: its name, and its worker
    processes (local) or cluster address and CPUs (Ray)."""

    executor: Required[str]
    jobs: int
    address: str
    cluster_cpus: float | None


class Executor(ABC):
    """Runs tasks; a context manager (``close`` releases workers or a cluster connection)."""

    name: str = "executor"

    @abstractmethod
    def run(self, tasks: Sequence[Task], opts: RunOptions,
            progress: Progress | None = None) -> ExecOutcome:
        """Run every task; ``progress(done, total, result)`` after each one that finishes.

        Returns the results in task order. Never raises KeyboardInterrupt: an
        interrupt ends the run with ``interrupted`` set and what finished.
        """

    def describe(self) -> ExecutorInfo:
        """What the report's ``meta`` records about this executor."""
        return {"executor": self.name}

    def close(self) -> None:
        """Release what the executor holds (safe to call twice)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def run_task(task: Task, opts: RunOptions) -> ScenarioResult:
    """Run one task in this process (what every backend calls in the end)."""
    return run_scenario_file(task.path, task.out_dir, opts)


def cut_short(task: Task, exc: BaseException) -> ScenarioResult:
    """The ``interrupted`` result of a task a stop signal cut short (its folder holds
    what was recorded; the suite names the scenario properly)."""
    why = (f"interrupted by {signal_name(exc)} while running (signals.csv and trace.rrd "
           "hold what was recorded)")
    return interrupted_result(Path(task.path).stem, task.path, "pass", why, task.out_dir)


class InlineExecutor(Executor):
    """In this process, in task order."""

    name = "local"

    def run(self, tasks: Sequence[Task], opts: RunOptions,
            progress: Progress | None = None) -> ExecOutcome:
        outcome = ExecOutcome()
        t: Task | None = None
        try:
            for t in tasks:
                res = run_task(t, opts)
                outcome.results.append(res)
                t = None
                if progress:
                    progress(len(outcome.results), len(tasks), res)
        except KeyboardInterrupt as exc:
            outcome.interrupted = True
            outcome.signame = signal_name(exc)
            if t is not None:
                outcome.results.append(cut_short(t, exc))
        return outcome

    def describe(self) -> ExecutorInfo:
        return {"executor": self.name, "jobs": 1}


def _orphaned(parent_pid: int | None) -> bool:
    """Whether this worker's parent is no longer ``parent_pid`` (None: not watched)."""
    return parent_pid is not None and os.getppid() != parent_pid


def _worker(tasks: Any, results: Any, opts: RunOptions, parent_pid: int | None = None) -> None:
    """A worker process: run tasks from ``tasks`` until the sentinel None.

    Ctrl-C is the parent's to handle (SIGINT ignored here); the parent stops a
    worker with SIGTERM, which interrupts the running scenario like Ctrl-C
    would, so it writes what it recorded and reports it ``interrupted``. A
    worker whose parent dies gets SIGTERM too (it never outlives the run).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, handle_stop_signal)
    task: Task | None = None
    try:
        if parent_pid is not None:
            die_with_parent(parent_pid)
        while (task := tasks.get()) is not None:
            results.put((task.index, run_task(task, opts)))
            task = None
            if _orphaned(parent_pid):
                # the parent is gone: take no new scenario, and do not wait at exit for
                # the result to reach a pipe nobody reads (the other workers hold its read
                # end open, so once it is full the write blocks for ever)
                results.cancel_join_thread()
                return
    except KeyboardInterrupt as exc:
        if _orphaned(parent_pid):
            os._exit(128 + signal.SIGTERM)  # orphaned: outputs written, nobody to report to
        if task is not None:
            results.put((task.index, cut_short(task, exc)))
        return


class ProcessExecutor(Executor):
    """``jobs`` worker processes of our own on this host, fed from one task queue."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise ConfigError("-j", str(jobs), "expected a whole number >= 1")
        self.jobs = jobs

    def describe(self) -> ExecutorInfo:
        return {"executor": self.name, "jobs": self.jobs}

    def run(self, tasks: Sequence[Task], opts: RunOptions,
            progress: Progress | None = None) -> ExecOutcome:
        ctx: Any = multiprocessing.get_context(
            "fork" if sys.platform.startswith("linux") else "spawn")
        tq, rq = ctx.Queue(), ctx.Queue()
        order = {t.index: k for k, t in enumerate(tasks)}
        for t in tasks:
            tq.put(t)
        for _ in range(self.jobs):
            tq.put(None)
        procs = [ctx.Process(target=_worker, args=(tq, rq, opts, os.getpid()), daemon=True)
                 for _ in range(min(self.jobs, len(tasks)))]
        for p in procs:
            p.start()
        outcome = ExecOutcome()
        by_index: dict[int, ScenarioResult] = {}
        try:
            while len(by_index) < len(tasks):
                try:
                    index, res = rq.get(timeout=_POLL_S)
                except queue.Empty:
                    if not any(p.is_alive() for p in procs):
                        break  # every worker is gone (killed from outside): report what came back
                    continue
                by_index[index] = res
                if progress:
                    progress(len(by_index), len(tasks), res)
        except KeyboardInterrupt as exc:
            outcome.interrupted = True
            outcome.signame = signal_name(exc)
            for p in procs:
                if p.is_alive():
                    p.terminate()  # SIGTERM: the running scenario writes what it recorded
        finally:
            for p in procs:
                p.join(timeout=_JOIN_S)
                if p.is_alive():
                    p.kill()
                    p.join()
            while True:  # results that arrived while stopping
                try:
                    index, res = rq.get_nowait()
                except queue.Empty:
                    break
                by_index[index] = res
        if not outcome.interrupted and len(by_index) < len(tasks):
            outcome.interrupted = True  # workers died before finishing
            outcome.signame = "SIGKILL"
        outcome.results = [by_index[i] for i in sorted(by_index, key=order.__getitem__)]
        return outcome


def local_executor(jobs: int = 1) -> Executor:
    """``-j 1``: this process; ``-j N``: N worker processes.

    Raises:
        ConfigError: ``jobs`` < 1.
    """
    if jobs < 1:
        raise ConfigError("-j", str(jobs), "expected a whole number >= 1")
    return InlineExecutor() if jobs == 1 else ProcessExecutor(jobs)


__all__ = [
    "ExecOutcome", "Executor", "ExecutorInfo", "InlineExecutor", "ProcessExecutor", "Progress", "Task",
    "cut_short", "local_executor", "run_task",
]
