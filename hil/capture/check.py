"""``hil check-log``: a captured CAN log through the same checks and outputs as a run.

:func:`prepare_check` reads, decodes and validates everything first (the capture,
the status DBC where it exists, the ``--expect`` file against the rebuilt
columns): bad input raises :class:`~firmware_bridge.errors.ConfigError` and
nothing is written. :func:`run_check` then runs the always-on checks those
signals allow (the others ``not_run``, naming the signal they need), the
expectations, and writes ``signals.csv`` and ``trace.rrd`` into the capture's
folder; the CLI writes ``report.json`` and ``junit.xml`` beside it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.errors import ConfigError
from firmware_bridge.yamlio import load_model
from hil.capture.decode import DecodedCapture, decode_capture, write_signals_csv
from hil.capture.status_frames import StatusDecoder
from hil.checks.always_on import run_checks
from hil.checks.base import CheckContext, reaction_bound_s
from hil.checks.expectations import evaluate
from hil.outputs.report import ScenarioResult
from hil.record.results import CheckResult, InjectedFault
from hil.record.signals import BASE_COLUMNS, violation_event
from hil.scenario.expect import Expectation, expectation_signals
from hil.scenario.schema import Scenario

#: column order of a capture's ``signals.csv``: the run's columns, then the drives' own
CAPTURE_COLUMNS: tuple[str, ...] = (*BASE_COLUMNS, "drive_left_axis_state",
                                    "drive_left_axis_error", "drive_right_axis_state",
                                    "drive_right_axis_error", "fault_cause",
                                    "status_v_cmd_mps", "status_omega_cmd_radps")


class ExpectFile(BaseModel):
    """An ``--expect`` file: ``expect:`` entries as in a scenario (README, Expectations)."""

    model_config = ConfigDict(extra="forbid")
    expect: list[Expectation] = Field(min_length=1)


@dataclass
class PreparedCheck:
    """A decoded capture and what to check it against, validated. With a scenario
    (a run's own capture): its injected faults, and the expectations it names that
    the capture cannot judge (``unjudged``: ``expect:<name>`` -> why)."""

    capture: Path
    name: str
    vehicle: VehicleConfig
    profile: RiderProfile
    decoded: DecodedCapture
    expect: list[Any]
    status_dbc: Path | None
    decode_s: float
    faults: list[InjectedFault] = field(default_factory=list)
    faults_known: bool = False
    time_tolerance_s: float = 0.0
    unjudged: dict[str, str] = field(default_factory=dict)
    #: the log is a wall-clock loop's own: its stops are timed on the ticks that ran
    wall_clock: bool = False


def load_expect(path: str | Path, columns: set[str]) -> list[Any]:
    """The expectations of an ``--expect`` file, each signal present in ``columns``.

    Raises:
        ConfigError: a bad file, or an expectation on a signal the capture did not give.
    """
    ef = load_model(path, ExpectFile)
    for i, e in enumerate(ef.expect):
        for sig in expectation_signals(e):
            if sig not in columns:
                hint = (" (needs the controller's status frames)" if sig in
                        ("state", "backward_gate", "intent_active", "fault_latched", "cop",
                         "pressure") else "")
                raise ConfigError(str(path), f"expect[{i}].signal", f"{sig!r} is not rebuilt "
                                  f"from this capture{hint}; it has: {', '.join(sorted(columns))}")
    return list(ef.expect)


def prepare_check(capture: str | Path, vehicle: VehicleConfig, profile: RiderProfile, *,
                  expect_path: str | Path | None = None,
                  status: StatusDecoder | None = None, scenario: Scenario | None = None,
                  time_tolerance_s: float = 0.0, wall_clock: bool = False) -> PreparedCheck:
    """Decode and validate everything; nothing is written.

    ``scenario``: the capture is that scenario's run (``hil check-log --scenario``): rows
    end at its ``duration_s``, its injected faults are known (``watchdog.reaction`` and
    ``watchdog.cause`` can run) and its expectations are judged where the capture has
    their signals (the others are listed in ``unjudged`` with why). ``vehicle`` should
    then be the one its checks judge against (:func:`scenario_vehicle`).
    ``time_tolerance_s``: as the run's (``observation.delivery_tolerance_s`` for a
    capture timed on the wire: process mode; 0 for the controller's own tick times);
    ``wall_clock``: those tick times come from a wall-clock loop (:func:`decode_capture`).

    Raises:
        ConfigError: bad input (see :mod:`hil.capture.decode`), or a bad ``--expect`` file.
    """
    t0 = time.perf_counter()
    p = Path(capture)
    until = None if scenario is None else scenario.duration_s
    decoded = decode_capture(p, vehicle, status=status, time_tolerance_s=time_tolerance_s,
                             until_s=until, wall_clock=wall_clock)
    columns = set(decoded.signals.columns)
    expect = [] if expect_path is None else load_expect(expect_path, columns)
    faults: list[InjectedFault] = []
    unjudged: dict[str, str] = {}
    if scenario is not None:
        for e in scenario.expect:
            missing = sorted(set(expectation_signals(e)) - columns)
            if missing:
                unjudged[f"expect:{e.name}"] = (f"needs signal {', '.join(missing)}, which "
                                                "the bus does not carry")
            else:
                expect.append(e)
        faults = [InjectedFault(f.t_s, f.until_s, f.kind, reaction_bound_s(f.kind, vehicle))
                  for f in scenario.faults]
    # a bench run's log is <scenario>/can.blf: name it after its folder
    name = p.parent.name if p.stem == "can" and p.parent.name else p.stem
    return PreparedCheck(p, name, vehicle, profile, decoded, expect,
                         None if status is None else status.path, time.perf_counter() - t0,
                         faults, scenario is not None, time_tolerance_s, unjudged, wall_clock)


def scenario_vehicle(scenario: Scenario) -> VehicleConfig:
    """The vehicle a scenario's run is judged against: its ``checks_vehicle``, else its
    own (with its ``limits_scale`` applied, as every mode runs it)."""
    res = scenario.resolved
    return res.checks_vehicle or res.vehicle


def _metrics(c: dict[str, np.ndarray], counts: dict[str, int]) -> dict[str, Any]:
    t = c["t_s"]
    out: dict[str, Any] = {
        "max_abs_v_mps": float(np.nanmax(np.abs(c["v_cmd_mps"]))),
        "max_abs_omega_radps": float(np.nanmax(np.abs(c["omega_cmd_radps"]))),
        "capture_span_s": float(t[-1] - t[0]),
    }
    if "x_m" in c:  # from the measured wheel speeds
        out["distance_m"] = float(np.hypot(np.diff(c["x_m"]), np.diff(c["y_m"])).sum())
        out["final_pose"] = {"x_m": float(c["x_m"][-1]), "y_m": float(c["y_m"][-1]),
                             "heading_rad": float(c["heading_rad"][-1])}
    out.update({f"frames_{k}": v for k, v in counts.items()})
    return out


def run_check(prep: PreparedCheck, out_dir: Path | None, *, trace: bool = True
              ) -> ScenarioResult:
    """Run the checks and expectations; write ``signals.csv`` (and ``trace.rrd``) to
    ``out_dir`` (None: write nothing, the verdicts only). Returns the result for
    ``report.json`` / ``junit.xml``.

    Raises:
        OSError: an output cannot be written.
    """
    t0 = time.perf_counter()
    sig = prep.decoded.signals
    # a capture does not say when a fault was injected: watchdog.reaction cannot run,
    # unless the capture is a scenario's own run (prepare_check's scenario)
    # a wall-clock loop's log: its stops timed on the ticks that ran, as the run's own
    # judge times them (no loop statistics: cycle.jitter is not judged from a capture)
    ctx = replace(CheckContext.from_vehicle(prep.vehicle, prep.faults,
                                            time_tolerance_s=prep.time_tolerance_s,
                                            ticks_run_clock=prep.wall_clock),
                  faults_known=prep.faults_known)
    checks: list[CheckResult] = run_checks(sig, ctx) + evaluate(prep.expect, sig,
                                                                late_s=prep.time_tolerance_s)
    checks += [CheckResult(n, "not_run", f"could not run from a capture: {why}")
               for n, why in prep.unjudged.items()]
    outputs = {"capture": str(prep.capture)}
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_signals_csv(sig, out_dir / "signals.csv", CAPTURE_COLUMNS)
        outputs["signals"] = str(out_dir / "signals.csv")
    events = list(sig.events)
    events += [violation_event(c) for c in checks if c.failed and c.t_s is not None]
    if trace and out_dir is not None:
        from hil.outputs.trace import TraceWriter  # the Rerun SDK only when tracing (~0.4 s)

        with TraceWriter(out_dir / "trace.rrd", scenario_name=f"capture {prep.name}",
                         vehicle=prep.vehicle, profile=prep.profile, adc_channels=(),
                         recording_id=None) as tw:
            tw.write_chunk(sig.columns)
            tw.write_events(events)
            tw.write_can_stats(prep.capture, first_frame_t_s=-prep.decoded.origin_s)
        outputs["trace"] = str(out_dir / "trace.rrd")
    metrics = _metrics(sig.columns, prep.decoded.counts)
    metrics["status_frames_decoded"] = prep.decoded.status
    metrics["run_time_origin_s"] = prep.decoded.origin_s   # run time 0, s into the capture
    metrics["status_dbc"] = str(prep.status_dbc) if prep.status_dbc else None
    span = float(sig.columns["t_s"][-1] - sig.columns["t_s"][0])
    return ScenarioResult.from_checks(
        prep.name, str(prep.capture), checks, metrics=metrics, outputs=outputs,
        duration_s=span, wall_time_s=round(prep.decode_s + time.perf_counter() - t0, 3))




__all__ = ["CAPTURE_COLUMNS", "ExpectFile", "PreparedCheck", "load_expect", "prepare_check",
           "run_check", "scenario_vehicle"]
