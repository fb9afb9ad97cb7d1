"""Run a study plan through the ordinary suite runner and read back every circuit.

:func:`run_plan` runs the planned scenarios (``-j N`` worker processes), then
reads each run's ``signals.csv``: the course checks again over the recorded
pose (:func:`hil.checks.lap.course_outcome`) give the circuits' finish
crossings, and :func:`hil.study.rate.circuit_metrics` T, J and F per circuit
at the metric rate and at the recording rate. One row per finished circuit.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from firmware_bridge.config import RiderProfile, load_profile, load_vehicle_and_profile
from hil.checks.lap import course_outcome
from hil.outputs.report import ScenarioResult
from hil.record.signals import Signals
from hil.run.runner import RunOptions
from hil.run.suite import load_suite, run_suite
from hil.sim.course import Course
from hil.study.protocol import INTERFACE_VEHICLES, Run
from hil.study.rate import circuit_metrics


@dataclass(frozen=True)
class PlanOutcome:
    """What a plan's runs gave: one row per finished circuit, one per run, the wall
    and simulated time (s), and whether it was interrupted."""

    circuits: list[dict[str, Any]]
    runs: list[dict[str, Any]]
    wall_s: float
    simulated_s: float
    interrupted: bool


def run_profile(run_dir: Path | None, interface: str) -> tuple[Any, RiderProfile]:
    """The vehicle of an interface and the rider profile a run used (its calibrated
    profile.yaml when the run wrote one, else the vehicle's nominal profile)."""
    vehicle, profile = load_vehicle_and_profile(INTERFACE_VEHICLES[interface])
    if run_dir is not None and (run_dir / "profile.yaml").exists():
        profile = load_profile(run_dir / "profile.yaml", vehicle)
    return vehicle, profile


def read_run(run: Run, res: ScenarioResult, course: Course, rate_hz: float
             ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """One run's row and its circuits' rows (module docstring)."""
    base = {"rider": run.rider, "session": run.session, "interface": run.interface,
            "order": run.order, "seed": run.seed}
    sig = res.outputs.get("signals")
    row: dict[str, Any] = {**base, "scenario": str(run.scenario), "signals": sig,
                           "verdict": res.verdict, "error": res.error,
                           "failed_checks": [f"{c.name}: {c.detail}" for c in res.failures],
                           "duration_s": res.duration_s, "wall_time_s": res.wall_time_s,
                           "circuits_finished": 0, "course_passed": False,
                           **stop_distance_fields(res)}
    if res.verdict == "error" or not sig:
        return row, []
    cols = Signals.read_csv(sig).columns
    outcome = course_outcome(course, cols)
    assert outcome is not None
    row["course_passed"] = outcome.passed
    if outcome.t_start_s is None:
        return row, []
    finishes = [t for k in range(run.circuits)
                if (t := outcome.gate_times_s.get("finish" if k == 0 else f"finish@{k + 1}"))
                is not None]
    vehicle, profile = run_profile(Path(sig).parent, run.interface)
    cms = circuit_metrics(cols, vehicle, profile.p_max, outcome.t_start_s, finishes, rate_hz)
    row["circuits_finished"] = len(cms)
    rows = [{**base, "circuit": c.circuit, "practice": run.practice_before + c.circuit,
             "T": c.T_s, "J": c.J, "F": 100.0 * c.F, "J_record": c.J_record,
             "F_record": 100.0 * c.F_record, "t0_s": c.t0_s, "tf_s": c.tf_s} for c in cms]
    return row, rows


def stop_distance_fields(res: ScenarioResult) -> dict[str, float | None]:
    """The run's longest stopping distance (m) and its bound (m), from its
    ``stop.distance`` check (None where the run has none)."""
    c = next((c for c in res.checks if c.name == "stop.distance"), None)
    return {"stop_distance_m": None if c is None else c.value,
            "stop_distance_bound_m": None if c is None else c.bound}


def run_plan(runs: Sequence[Run], out: Path, course: Course, rate_hz: float, *, jobs: int,
             trace: bool = False,
             progress: Callable[[int, int, ScenarioResult], None] | None = None
             ) -> PlanOutcome:
    """Run every planned scenario into ``out`` and read back every circuit.

    Raises:
        ConfigError: a planned scenario is invalid (nothing runs).
    """
    entries = load_suite([r.scenario for r in runs])  # validated before anything runs
    opts = RunOptions(trace=trace, can_log_suffix=None, stop_after_lap=True)
    t0 = time.perf_counter()
    outcome = run_suite(entries, out, opts, jobs=jobs, progress=progress)
    wall = time.perf_counter() - t0
    by_path = {Path(r.file).resolve(): r for r in outcome.results}
    run_rows: list[dict[str, Any]] = []
    circuits: list[dict[str, Any]] = []
    for r in runs:
        res = by_path.get(r.scenario.resolve())
        if res is None:
            continue
        row, rows = read_run(r, res, course, rate_hz)
        run_rows.append(row)
        circuits.extend(rows)
    sim = sum(float(r["duration_s"] or 0.0) for r in run_rows)
    return PlanOutcome(circuits, run_rows, wall, sim, outcome.interrupted)





def run_study(course: str, riders: Sequence[str], interfaces: Sequence[str],
              sessions: Sequence[int], circuits: int, seed: int, out: Path,
              control: dict[str, Any], *, rate_hz: float, jobs: int,
              course_over: dict[str, Any] | None = None, trace: bool = False,
              progress: Callable[[int, int, ScenarioResult], None] | None = None
              ) -> tuple[list[Run], PlanOutcome]:
    """Plan (hil.study.protocol.plan_runs) into ``out/scenarios`` and run into
    ``out/runs``; the plan and its outcome.

    Raises:
        ConfigError: bad plan parameters or an invalid scenario (nothing runs).
    """
    from hil.sim.course import build_course, course_spec
    from hil.study.protocol import plan_runs

    runs = plan_runs(course, riders, interfaces, sessions, circuits, seed, out / "scenarios",
                     control, course_over)
    spec = course_spec({"name": course, **(course_over or {}), "laps": circuits})
    return runs, run_plan(runs, out / "runs", build_course(spec), rate_hz, jobs=jobs,
                          trace=trace, progress=progress)
__all__ = ["PlanOutcome", "read_run", "run_plan", "run_profile", "run_study",
           "stop_distance_fields"]
