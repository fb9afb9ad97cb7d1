"""Running a suite of scenarios: discovery, filtering, validation first, ``-j N``.

All scenario files are loaded and validated before anything runs, so a bad
file stops the suite with one line (exit 2) and nothing is run. Scenarios then
run in order (or in ``jobs`` worker processes, with the same results) and the
report is written even when the run is interrupted. Where they run is an
:class:`~hil.run.executors.Executor`'s job (this process, worker processes, Ray).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from firmware_bridge.errors import ConfigError
from hil.outputs.report import ScenarioResult
from hil.run.executors import Executor, Task, local_executor
from hil.run.interruption import interrupted_result
from hil.run.runner import RunOptions
from hil.scenario.load import load_scenario
from hil.scenario.schema import Scenario

SCENARIO_SUFFIXES = (".yaml", ".yml")
#: folders of support files that scenarios refer to (vehicle files, rider
#: profiles), skipped when a folder is searched for scenarios
SUPPORT_DIRS = ("vehicles", "profiles")
#: scenarios for ``hil run --dut process`` (wall clock): found in a folder search
#: only when that folder itself is named (``hil run --dut process scenarios/process``;
#: ``pins``: ``hil run --dut process --stimulus dac scenarios/pins``)
PROCESS_DIRS = ("process", "pins")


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
                            or part in PROCESS_DIRS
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


def display_names(entries: Sequence[SuiteEntry]) -> dict[str, str]:
    """Each entry's file -> the name its run shows (tables, report.json, JUnit): the
    scenario's own name, or, where two entries of the suite share it (``both_thumbs``
    in ``backward/`` and in ``cia402/backward/``), its path below the suite's folder
    (``cia402/backward/both_thumbs``), unique as its output folder is."""
    own = {str(e.path): e.scenario.name or e.path.stem for e in entries}
    names = list(own.values())
    return {str(e.path): (e.out_name.replace("__", "/") if names.count(own[str(e.path)]) > 1
                          else own[str(e.path)]) for e in entries}


def _named(res: ScenarioResult, names: dict[str, str]) -> ScenarioResult:
    name = names.get(res.file, res.name)
    return res if name == res.name else replace(res, name=name)


def run_suite(
    entries: Sequence[SuiteEntry],
    out_dir: Path,
    opts: RunOptions,
    jobs: int = 1,
    progress: Callable[[int, int, ScenarioResult], None] | None = None,
    executor: Executor | None = None,
) -> SuiteOutcome:
    """Run every entry on ``executor`` (default: :func:`hil.run.executors.local_executor`
    with ``jobs``); results come back in suite order whatever the executor, one per
    entry: an ``interrupted`` one for a scenario a stop signal cut short or kept
    from starting."""
    tasks = [Task(i, e.path, out_dir / e.out_name) for i, e in enumerate(entries)]
    ex = executor if executor is not None else local_executor(jobs)
    names = display_names(entries)
    shown = None if progress is None else (
        lambda k, n, r: progress(k, n, _named(r, names)))
    done = ex.run(tasks, opts, shown)
    by_file = {r.file: r for r in done.results}
    by_index = {i: by_file[str(e.path)] for i, e in enumerate(entries) if str(e.path) in by_file}
    for i, res in list(by_index.items()):  # an executor knows only the file: name the scenario
        if res.verdict == "interrupted":
            by_index[i] = _unfinished(entries[i], out_dir, res.error or "interrupted")
    signame = done.signame or ("SIGINT" if done.interrupted else None)
    if done.interrupted:
        _fill_unfinished(entries, out_dir, by_index, signame or "SIGINT")
    return SuiteOutcome(results=[_named(by_index[i], names) for i in sorted(by_index)],
                        interrupted=done.interrupted, signame=signame)


def timestamp_dir(base: Path) -> Path:
    """``runs/<timestamp>/``, unique."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = base / stamp
    n = 1
    while out.exists():
        n += 1
        out = base / f"{stamp}-{n}"
    return out
