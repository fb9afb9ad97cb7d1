"""A worker of ``-j N`` (:func:`hil.run.executors._worker`) whose parent is gone."""

from __future__ import annotations

import multiprocessing
import os
from types import SimpleNamespace

import pytest

from hil.run import executors

#: more than a pipe holds (64 KiB on Linux): the result stays in the queue's buffer
BIG_RESULT_BYTES = 1 << 20
#: a generous sanity bound on a worker's exit (it is immediate when nothing blocks it)
EXIT_BOUND_S = 20.0


def test_an_orphaned_worker_exits_though_its_result_cannot_be_delivered(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The parent dies while a scenario runs: the worker puts the result (the scenario was
    cut short by the parent's death signal), sees it is orphaned and exits. The result's
    pipe is full and nobody reads it (the other workers hold its read end open): exit must
    not wait for the queue's feeder thread to write it (a fresh-clone CI's worker hung so
    until the suite's end)."""
    ctx = multiprocessing.get_context("fork")
    tasks, results = ctx.Queue(), ctx.Queue()
    tasks.put(SimpleNamespace(index=0))
    tasks.put(None)
    monkeypatch.setattr(executors, "die_with_parent", lambda pid: None)
    monkeypatch.setattr(executors, "run_task", lambda task, opts: b"x" * BIG_RESULT_BYTES)
    # the parent is gone by the time the scenario has returned (init adopted the worker)
    monkeypatch.setattr(executors.os, "getppid", lambda: 1)
    worker = ctx.Process(target=executors._worker, args=(tasks, results, None, os.getpid()))
    worker.start()
    try:
        worker.join(EXIT_BOUND_S)
        assert worker.exitcode is not None, (
            "the orphaned worker still waits to deliver a result nobody reads")
        assert worker.exitcode == 0
    finally:
        if worker.is_alive():
            worker.kill()
            worker.join()
        tasks.close()
        results.close()
        results.cancel_join_thread()
