"""A ``hil bench`` session: its options, the scaled limits, and the order of its scenarios.

:func:`run_session` runs a session's scenarios one after the other with a
``run_one`` (the in-process rig: :func:`hil.run.bench.run_bench_scenario`; the
controller as its own process: :mod:`hil.run.bench_process`) until done,
interrupted (SIGINT/SIGTERM) or aborted, and reports every scenario that did not
run. The limits are those of :func:`~hil.scenario.limits.scaled_vehicle` (25 % by
default, never above 100 %).
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Required, TypedDict

from firmware_bridge.config import CanConfig, VehicleConfig
from firmware_bridge.errors import CanLinkError
from firmware_bridge.rt import StopRequest
from hil.checks import bench as bc
from hil.outputs.report import ScenarioResult
from hil.run.interruption import interrupted_result
from hil.run.suite import SuiteEntry, display_names
from hil.scenario.limits import DEFAULT_LIMITS_SCALE, scaled_vehicle


class BusRecord(TypedDict):
    """The bench's bus: python-can interface, channel, bitrate (bit/s), backend options."""

    interface: str
    channel: str
    bitrate: int
    options: dict[str, Any]


class StartupRecord(TypedDict):
    """The drives' start-up: whether they came up, the start sequence's message, how long
    it took (s) and where the CAN log's first frame lies before run time 0 (s)."""

    ready: bool
    message: str
    duration_s: float
    can_log_offset_s: float


class EndedRecord(TypedDict, total=False):
    """How a bench scenario ended: why, at what run time (s), the controller's fault (its
    cause, ``FaultCause.as_dict()``, and time, s), the program's exit code (``--dut
    process``), what happened to the drives after a crash."""

    reason: Required[str]
    t_s: float
    cause: dict[str, object] | None
    fault_t_s: float | None
    exit_code: int
    note: str


class BenchSection(TypedDict, total=False):
    """A scenario's ``bench`` section of report.json, keys in this order: the scaled
    limits, bus, start-up, real-time settings (and the gc figures), check parameters,
    link counters, how it ended, then the hardware checks' figures (``drives`` per side,
    ``loop``); ``--dut process`` has ``dut`` first and ``fallback_stop`` last. A scenario
    that did not run has only ``ended``."""

    dut: str
    limits_scale: float
    limits: dict[str, Any]
    bus: BusRecord
    startup: StartupRecord
    realtime: dict[str, Any]
    params: dict[str, Any]
    link_counters: dict[str, int]
    ended: EndedRecord
    drives: dict[str, Any]
    loop: dict[str, Any]
    fallback_stop: str
    #: ``--stimulus dac``: the program is the user's (what the bench did not judge)
    program: str


@dataclass(frozen=True)
class BenchOptions:
    """One bench session: the scaled vehicle, its bus, the check parameters, outputs."""

    vehicle: VehicleConfig
    can_cfg: CanConfig
    limits_scale: float
    params: bc.BenchParams = field(default_factory=bc.BenchParams)
    trace: bool = True
    can_log_suffix: str = ".blf"
    realtime: dict[str, str] = field(default_factory=dict)
    #: also stream the trace to the Rerun viewer at this gRPC URL (``--live``, hil.outputs.live)
    live_url: str | None = None
    #: ``--stimulus``: ``inject`` (the bench starts the program on its injection port) or
    #: ``dac`` (the program runs already, started by the user with ``--adc ads1256``; the
    #: bench writes the DAC at its pins: hil.run.bench_process)
    stimulus: str = "inject"



@dataclass
class BenchOutcome:
    """A session's results, one ``bench`` section per result, and how it ended."""

    results: list[ScenarioResult] = field(default_factory=list)
    benches: list[BenchSection] = field(default_factory=list)
    interrupted: bool = False
    aborted: str | None = None



#: one scenario of a bench session: (result, bench record, why the session must stop or None)
RunOne = Callable[[SuiteEntry, Path, BenchOptions, StopRequest],
                  tuple[ScenarioResult, BenchSection, str | None]]


def run_session(entries: list[SuiteEntry], out_dir: Path, opts: BenchOptions, run_one: RunOne,
                *, abort_on: tuple[type[BaseException], ...] = (CanLinkError,),
                crash_note: str = "the drives were stopped") -> BenchOutcome:
    """Run the scenarios in order with ``run_one`` until done, interrupted (SIGINT/SIGTERM)
    or aborted (an ``abort_on`` error, a reason ``run_one`` returns, an exception).
    Every scenario that did not run is reported as such: a session is OK only when
    every scenario ran. ``crash_note`` says in the record what happened to the drives."""
    out = BenchOutcome()
    names = display_names(entries)
    with StopRequest().installed() as stop:
        for e in entries:
            if stop.requested:
                out.interrupted = True
                break
            name = names[str(e.path)]
            try:
                res, bench, abort = run_one(e, out_dir / e.out_name, opts, stop)
            except KeyboardInterrupt:
                out.interrupted = True
                out.results.append(ScenarioResult(name=name, file=str(e.path), verdict="error",
                                                  error="interrupted twice: stopped at once"))
                out.benches.append({"ended": {"reason": "interrupted at once"}})
                break
            except abort_on as err:
                out.aborted = str(err)
                out.results.append(ScenarioResult(name=name, file=str(e.path), verdict="error",
                                                  expected_verdict=e.scenario.expected_verdict,
                                                  error=f"session aborted: {err}"))
                out.benches.append({"ended": {"reason": "aborted"}})
                break
            except Exception:  # noqa: BLE001 - a crash ends the session, reported
                out.results.append(ScenarioResult(name=name, file=str(e.path), verdict="error",
                                                  error=traceback.format_exc()))
                out.benches.append({"ended": {"reason": "exception", "note": crash_note}})
                out.aborted = "exception: " + traceback.format_exc().strip().splitlines()[-1]
                break
            out.results.append(res if res.name == name else replace(res, name=name))
            out.benches.append(bench)
            if abort is not None:
                out.aborted = abort
                break
            if stop.requested:
                out.interrupted = True
                break
    why = (f"not run: the session was aborted ({out.aborted})" if out.aborted is not None
           else "not run: the session was interrupted")
    for e in entries[len(out.results):]:
        out.results.append(interrupted_result(names[str(e.path)], e.path,
                                              e.scenario.expected_verdict, why))
        out.benches.append({"ended": {"reason": "not run"}})
    return out



__all__ = ["DEFAULT_LIMITS_SCALE", "BenchOptions", "BenchOutcome", "BenchSection", "BusRecord",
           "EndedRecord", "RunOne", "StartupRecord", "run_session", "scaled_vehicle"]
