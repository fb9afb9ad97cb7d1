"""Running a suite of scenarios: discovery, filtering, validation first, ``-j N``.

All scenario files are loaded and validated before anything runs, so a bad
file stops the suite with one line (exit 2) and nothing is run. Scenarios then
run in order (or in ``jobs`` worker processes, with the same results) and the
report is written even when the run is interrupted.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from firmware_bridge.errors import ConfigError
from hil.interruption import (
    die_with_parent,
    handle_stop_signal,
    interrupted_result,
    signal_name,
)
from hil.report import ScenarioResult
from hil.runner import RunOptions, run_scenario_file
from hil.scenario import Scenario, load_scenario

SCENARIO_SUFFIXES = (".yaml", ".yml")
#: how often the parent looks for dead workers, and how long it waits for one to stop, s
_POLL_S = 0.5
_JOIN_S = 30.0
#: folders of support files that scenarios refer to (vehicle files, rider
#: profiles), skipped when a folder is searched for scenarios
SUPPORT_DIRS = ("vehicles", "profiles")


@dataclass(frozen=True)
class SuiteEntry:
    """One scenario of a suite: its file, its loaded form and its output folder name."""

    path: Path
    scenario: Scenario
    out_name: str


@dataclass
class SuiteOutcome:
    """Results in suite order, one per entry (``interrupted`` ones for scenarios a stop
    signal cut short or kept from starting); ``signame`` the signal that stopped the run."""

    results: list[ScenarioResult] = field(default_factory=list)
    interrupted: bool = False
    signame: str | None = None


def _unfinished(e: SuiteEntry, out_dir: Path, why: str) -> ScenarioResult:
    return interrupted_result(e.scenario.name or e.path.stem, e.path,
                              e.scenario.expected_verdict, why, out_dir / e.out_name)


def _fill_unfinished(entries: Sequence[SuiteEntry], out_dir: Path,
                     by_index: dict[int, ScenarioResult], signame: str) -> None:
    """An ``interrupted`` result for every entry without a result (never started)."""
    for i, e in enumerate(entries):
        if i not in by_index:
            by_index[i] = _unfinished(e, out_dir, f"not run: the run was stopped ({signame}) "
                                      "before this scenario finished")


def discover(paths: Sequence[str | Path]) -> list[Path]:
    """Scenario files named by ``paths`` (files, or folders searched recursively,
    skipping hidden names and :data:`SUPPORT_DIRS`).

    Raises:
        ConfigError: a path does not exist, or a folder holds no scenario.
    """
    found: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            files = sorted(
                f for f in p.rglob("*")
                if f.suffix in SCENARIO_SUFFIXES and f.is_file()
                and not any(part.startswith(".") or part in SUPPORT_DIRS
                            for part in f.relative_to(p).parts[:-1])
                and not f.name.startswith(".")
            )
            if not files:
                raise ConfigError(str(p), "", "no scenario files (*.yaml) in this folder")
            found.extend(files)
        elif p.is_file():
            found.append(p)
        else:
            raise ConfigError(str(p), "", "no such scenario file or folder")
    seen: set[Path] = set()
    unique = []
    for f in found:
        key = f.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(f)
    return unique


def _out_name(path: Path, roots: Sequence[Path]) -> str:
    for root in roots:
        try:
            rel = path.resolve().relative_to(root.resolve())
        except ValueError:
            continue
        if rel.parts:
            return "__".join(rel.with_suffix("").parts)
    return path.stem


def load_suite(paths: Sequence[str | Path], patterns: Sequence[str] = ()) -> list[SuiteEntry]:
    """Discover, validate and filter (``-k``: case-insensitive substring of name or path).

    Raises:
        ConfigError: the first bad scenario file (nothing is run).
    """
    files = discover(paths)
    roots = [Path(p) if Path(p).is_dir() else Path(p).parent for p in paths]
    entries = []
    for f in files:
        sc = load_scenario(f)
        entries.append(SuiteEntry(f, sc, _out_name(f, roots)))
    if patterns:
        pats = [p.lower() for p in patterns]
        entries = [e for e in entries
                   if any(p in (e.scenario.name or e.path.stem).lower() or p in str(e.path).lower()
                          for p in pats)]
    names = [e.out_name for e in entries]
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise ConfigError(str(paths[0]), "", f"two scenarios share the output name {min(dupes)!r}")
    return entries


def run_suite(
    entries: Sequence[SuiteEntry],
    out_dir: Path,
    opts: RunOptions,
    jobs: int = 1,
    progress: Callable[[int, int, ScenarioResult], None] | None = None,
) -> SuiteOutcome:
    """Run every entry; results come back in suite order whatever ``jobs`` is."""
    outcome = SuiteOutcome()
    total = len(entries)
    done = 0
    if jobs <= 1:
        try:
            for e in entries:
                res = run_scenario_file(e.path, out_dir / e.out_name, opts)
                outcome.results.append(res)
                done += 1
                if progress:
                    progress(done, total, res)
        except KeyboardInterrupt as exc:
            outcome.interrupted = True
            outcome.signame = signal_name(exc)
            if done < total:
                outcome.results.append(_unfinished(
                    entries[done], out_dir, f"interrupted by {outcome.signame} while running "
                    "(signals.csv and trace.rrd hold what was recorded)"))
            by_index = dict(enumerate(outcome.results))
            _fill_unfinished(entries, out_dir, by_index, outcome.signame)
            outcome.results = [by_index[i] for i in sorted(by_index)]
        return outcome
    return _run_parallel(entries, out_dir, opts, jobs, progress)


def _worker(tasks: Any, results: Any, out_dir: Path, opts: RunOptions,
            parent_pid: int | None = None) -> None:
    """A worker process: run scenarios from ``tasks`` until the sentinel None.

    Ctrl-C is the parent's to handle (SIGINT ignored here); the parent stops a
    worker with SIGTERM, which interrupts the running scenario like Ctrl-C
    would, so it writes what it recorded and reports it ``interrupted``. A
    worker whose parent dies gets SIGTERM too (it never outlives the run).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, handle_stop_signal)
    item = None
    try:
        if parent_pid is not None:
            die_with_parent(parent_pid)
        while (item := tasks.get()) is not None:
            index, path, out_name = item
            results.put((index, run_scenario_file(path, out_dir / out_name, opts)))
            item = None
            if parent_pid is not None and os.getppid() != parent_pid:
                return  # the parent is gone: take no new scenario
    except KeyboardInterrupt as exc:
        if parent_pid is not None and os.getppid() != parent_pid:
            os._exit(128 + signal.SIGTERM)  # orphaned: outputs written, nobody to report to
        if item is not None:
            index, path, out_name = item
            why = (f"interrupted by {signal_name(exc)} while running (signals.csv and "
                   "trace.rrd hold what was recorded)")
            results.put((index, interrupted_result(Path(path).stem, path, "pass", why,
                                                   out_dir / out_name)))
        return


def _run_parallel(entries: Sequence[SuiteEntry], out_dir: Path, opts: RunOptions, jobs: int,
                  progress: Callable[[int, int, ScenarioResult], None] | None) -> SuiteOutcome:
    """``jobs`` worker processes fed from one task queue; results in suite order."""
    ctx: Any = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    tasks, results = ctx.Queue(), ctx.Queue()
    for i, e in enumerate(entries):
        tasks.put((i, e.path, e.out_name))
    for _ in range(jobs):
        tasks.put(None)
    procs = [ctx.Process(target=_worker, args=(tasks, results, out_dir, opts, os.getpid()),
                         daemon=True)
             for _ in range(min(jobs, len(entries)))]
    for p in procs:
        p.start()
    outcome = SuiteOutcome()
    by_index: dict[int, ScenarioResult] = {}
    try:
        while len(by_index) < len(entries):
            try:
                index, res = results.get(timeout=_POLL_S)
            except queue.Empty:
                if not any(p.is_alive() for p in procs):
                    break  # every worker is gone (killed from outside): report what came back
                continue
            by_index[index] = res
            if progress:
                progress(len(by_index), len(entries), res)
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
                index, res = results.get_nowait()
            except queue.Empty:
                break
            by_index[index] = res
    if not outcome.interrupted and len(by_index) < len(entries):
        outcome.interrupted = True  # workers died before finishing
        outcome.signame = "SIGKILL"
    for i, res in list(by_index.items()):  # a worker knows only the file: add the scenario's
        if res.verdict == "interrupted":
            by_index[i] = _unfinished(entries[i], out_dir, res.error or "interrupted")
    _fill_unfinished(entries, out_dir, by_index, outcome.signame or "SIGINT")
    outcome.results = [by_index[i] for i in sorted(by_index)]
    return outcome


def timestamp_dir(base: Path) -> Path:
    """``runs/<timestamp>/``, unique."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = base / stamp
    n = 1
    while out.exists():
        n += 1
        out = base / f"{stamp}-{n}"
    return out
