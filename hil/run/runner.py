"""Running one scenario: stimulus → rig → scheduler → signals → checks → outputs.

``run_scenario_file`` never raises for a scenario problem: a bad file or a
crash becomes an ``error`` result with its message (or traceback), so a suite
goes on. The outputs are written in a ``finally`` (also on Ctrl-C, which is
re-raised after them): ``signals.csv``, the CAN log, ``trace.rrd``, and for a
calibrating scenario the ``profile.yaml`` it made.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from firmware_bridge.adc import AdcSource
from firmware_bridge.can.bus import open_bus
from firmware_bridge.clock import SimClock, WallClock
from firmware_bridge.config import (
    RiderProfile,
    VehicleConfig,
    load_profile,
    nominal_profile_path,
)
from firmware_bridge.errors import ConfigError, QoloError
from firmware_bridge.scheduler import Scheduler
from hil.checks.base import reaction_bound_s
from hil.checks.bench import BenchParams
from hil.checks.golden import stream_digest
from hil.checks.judge import RunJudge
from hil.dut.faults import sim_fault
from hil.dut.rig import Rig, TimedAction
from hil.dut.rogue import Rogue
from hil.outputs.report import Metrics, ScenarioResult, fault_records
from hil.record.results import CheckResult, InjectedFault
from hil.record.signals import CsvSink, Event, Signals, violation_event
from hil.riders.closed_loop import ClosedLoopAdc
from hil.run.interruption import raise_if_stopped, stop_requested, stopping
from hil.scenario import faults as sf
from hil.scenario import schema as sc
from hil.scenario.load import load_scenario
from hil.scenario.profile import scenario_profile
from hil.scenario.replay_adc import BlockReplayAdc, ReplayAdc
from hil.scenario.stimulus import StreamedStimulus, build_stimulus

if TYPE_CHECKING:  # the Rerun SDK is imported only when a trace is written (~half the
    # start-up of a CLI process that writes none)
    from hil.outputs.trace import TraceWriter

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class RunOptions:
    """How to run: ``realtime`` wall clock, ``seed`` override, outputs to write
    (``can_log_suffix`` None: no CAN log)."""

    realtime: bool = False
    seed: int | None = None
    trace: bool = True
    can_log_suffix: str | None = ".blf"
    update_golden: bool = False
    #: also stream the trace to the Rerun viewer at this gRPC URL (``--live``, hil.outputs.live)
    live_url: str | None = None
    #: closed-loop riders: end the run once the lap is done and the vehicle is still
    stop_after_lap: bool = False
    #: the bench config (``--bench-config``; None: its defaults): a wall-clock run's
    #: jitter bound
    bench: BenchParams | None = None


def scenario_meets_expectation(res: ScenarioResult) -> bool:
    """A scenario met its expected verdict (negative scenarios must fail a check)."""
    return res.suite_passed


def suite_meets_expectations(results: Sequence[ScenarioResult]) -> bool:
    return all(scenario_meets_expectation(r) for r in results)


def _ns(t_s: float) -> int:
    return round(t_s * NS_PER_S)


def drive_actions(rig: Rig, scn: sc.Scenario) -> list[TimedAction]:
    """The fault timeline of the drive- and link-side faults (the simulated drives'
    from :meth:`hil.sim.base.SimPairABC.timeline`), in the scenario's order."""
    acts: list[TimedAction] = []
    sims = rig.sims
    for f in scn.faults:
        if isinstance(f, sf.SENSOR_FAULTS):
            continue
        if isinstance(f, (sf.DutFreeze, *sf.PIN_FAULTS)):
            continue  # the controller's own process: process mode only (refused here)
        if isinstance(f, sf.RogueSender):
            acts.append(TimedAction(_ns(f.t_s), f"rogue sender: {len(f.frames)} frame(s) at "
                                    f"{f.rate_hz:g} Hz on id(s) "
                                    f"{', '.join(sorted({f'0x{r.id:03X}' for r in f.frames}))}",
                                    lambda: None))
            rig.add_ticker(Rogue(f, open_bus(rig.can_cfg)))
            continue
        if isinstance(f, sf.CanSendFailure):
            def on(r: Rig = rig) -> None:
                r.link_bus.failing = True

            def off(r: Rig = rig) -> None:
                r.link_bus.failing = False
            acts.append(TimedAction(_ns(f.t_s), "CAN send failure injected", on))
            if f.until_s is not None:
                acts.append(TimedAction(_ns(f.until_s), "CAN send failure cleared", off))
            continue
        if sims is not None:
            acts += [TimedAction(_ns(s.t_s), s.text, s.apply)
                     for s in sims.timeline([sim_fault(f, rig.vehicle)])]
    return acts


def run_scenario(scn: sc.Scenario, out_dir: Path, opts: RunOptions) -> ScenarioResult:
    """Run a loaded scenario and write its outputs under ``out_dir``.

    Raises:
        QoloError: configuration problems found while building the run.
        KeyboardInterrupt: after the outputs recorded so far are written.
    """
    res = scn.resolved
    for i, f in enumerate(scn.faults):
        if isinstance(f, sf.DutFreeze):
            raise ConfigError(str(res.file), f"faults[{i}].kind", "dut_freeze only with hil "
                              "run --dut process (stops the controller's own process)")
        if isinstance(f, sf.PIN_FAULTS):
            raise ConfigError(str(res.file), f"faults[{i}].kind", f"{f.kind} only with hil "
                              "run --dut process --stimulus dac (a fault at the ADC's pins)")
    if scn.dut_kill_s is not None:
        raise ConfigError(str(res.file), "dut_kill_s", "only with hil run --dut process "
                          "(kills the controller's own process)")
    vehicle = res.vehicle
    name = scn.name or res.file.stem
    seed = scn.seed if opts.seed is None else opts.seed
    profile, adc, rng_sim = prepare_inputs(scn, vehicle, out_dir, seed)
    clock = WallClock(spin_ns=vehicle.motion.wall_spin_ns) if opts.realtime else SimClock()
    sched = Scheduler(clock)
    trace = open_trace(scn, out_dir, name, vehicle, profile,
                       live_url=opts.live_url) if opts.trace else None
    can_log = None if opts.can_log_suffix is None else out_dir / f"can{opts.can_log_suffix}"
    # the table is never held: each chunk of rows goes to signals.csv, the trace and the
    # judge (checks, expectations, metrics, golden stream), then its buffer is reused
    rig = Rig(vehicle, profile, adc, sched, can_log_path=can_log, simulate_drives=True,
              sim_params=scn.drives, rng=rng_sim, frame_stats=trace is not None,
              keep_signals=False)
    rec = rig.recorder
    judge = make_judge(scn, vehicle, profile, rec.names, opts)
    csv = CsvSink(out_dir / "signals.csv", rec.names)
    rec.add_sink(csv.write_chunk)
    if trace is not None:
        rec.add_sink(trace.write_chunk)
    rec.add_sink(judge.feed)
    rig.add_actions(drive_actions(rig, scn))
    rig.add_tasks()
    if trace is not None and opts.live_url is not None:
        trace.attach(sched, rec)  # type: ignore[attr-defined]  # a LiveTrace
    if isinstance(adc, ClosedLoopAdc):
        adc.bind(rig.plant, sched.stop if opts.stop_after_lap else None)
    end_ns = _ns(scn.duration_s)
    wall0 = time.perf_counter()
    completed = False
    try:
        with stopping(sched):  # SIGINT/SIGTERM: the scheduler stops after its task
            sched.run(until_ns=end_ns)
        completed = stop_requested() is None
        end_ns = min(end_ns, sched.clock.now_ns())  # a closed-loop lap may end the run early
    finally:
        rig.shutdown(end_ns)
        adc.close()
        try:
            rec.flush()  # the last rows to signals.csv, the trace and the judge
        finally:
            csv.close()
            if trace is not None and not completed:  # crash or a stop: keep what was recorded
                close_trace(trace, rig, rec.events, send_pending=False)
    raise_if_stopped()  # a cooperative stop: the outputs are written, now report it
    wall_s = time.perf_counter() - wall0
    checks = judge.verdicts(rec.events, sched)
    return finish_result(scn, name, profile, None, checks, rig, out_dir, trace, can_log,
                         duration_s=end_ns / NS_PER_S, wall_s=wall_s, judge=judge,
                         events=rec.events)


def make_judge(scn: sc.Scenario, vehicle: VehicleConfig, profile: RiderProfile | None,
               columns: Sequence[str], opts: RunOptions) -> RunJudge:
    """The streaming judge of a run (checks, expectations, metrics, golden stream).
    ``vehicle`` is the one that runs (the bench's has scaled limits); ``profile`` None:
    no metrics."""
    checks_vehicle = scn.resolved.checks_vehicle or vehicle
    faults = [InjectedFault(f.t_s, f.until_s, f.kind, reaction_bound_s(f.kind, checks_vehicle))
              for f in scn.faults]
    jitter_bound_ns = (opts.bench or BenchParams()).jitter_bound_ns if opts.realtime else None
    return RunJudge(scn, vehicle, profile, columns, faults, realtime=opts.realtime,
                    jitter_bound_ns=jitter_bound_ns,
                    compare_golden=not opts.realtime and opts.seed is None,
                    update_golden=opts.update_golden)


def prepare_inputs(scn: sc.Scenario, vehicle: VehicleConfig, out_dir: Path,
                   seed: int) -> tuple[RiderProfile, AdcSource, np.random.Generator]:
    """A scenario's rider profile (made by Algorithm 1 first with ``calibrate``), its
    ADC (the replay, or a closed-loop rider's) and the drive simulators' generator,
    all from ``seed``; creates ``out_dir``.

    Raises:
        QoloError: the calibration or the stimulus cannot be built.
    """
    rng = np.random.default_rng(seed)
    rng_cal, rng_stim, rng_sim = rng.spawn(3)
    out_dir.mkdir(parents=True, exist_ok=True)
    profile = scenario_profile(scn, out_dir, rng_cal)
    res = scn.resolved
    if res.closed_loop is not None:
        assert res.course is not None  # checked at load
        # the rider believes in the postures of its calibration sweep: the nominal β
        nominal = load_profile(nominal_profile_path(res.vehicle_path), vehicle)
        return profile, ClosedLoopAdc(vehicle, profile, res.rider, res.closed_loop, res.course,
                                      list(nominal.beta), rng_stim, res.interface), rng_sim
    if res.recording is None:  # made block by block as the run reads it (bounded memory)
        blocks = StreamedStimulus(scn, vehicle, profile, rng_stim)
        return profile, BlockReplayAdc(vehicle.channels, blocks), rng_sim
    stim = build_stimulus(scn, vehicle, profile, rng_stim)  # a recording is held whole
    adc = ReplayAdc(vehicle.channels, stim.t_ns, stim.values, stim.frozen)
    return profile, adc, rng_sim


def stimulus_samples(scn: sc.Scenario, vehicle: VehicleConfig, profile: RiderProfile,
                     seed: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The samples :func:`prepare_inputs`' ADC serves for ``seed`` (made again, the same
    generator): (times ns, values (T, n)) of the samples taken (not frozen), or None for
    a closed-loop rider (its samples are made in the loop)."""
    res = scn.resolved
    if res.closed_loop is not None:
        return None
    rng_stim = np.random.default_rng(seed).spawn(3)[1]
    if res.recording is None:
        blocks = list(StreamedStimulus(scn, vehicle, profile, rng_stim))
        t = np.concatenate([b[0] for b in blocks]) if blocks else np.empty(0, np.int64)
        values = (np.concatenate([b[1] for b in blocks]) if blocks
                  else np.empty((0, len(vehicle.channels))))
        frozen = np.concatenate([b[2] for b in blocks]) if blocks else np.empty(0, bool)
    else:
        stim = build_stimulus(scn, vehicle, profile, rng_stim)
        t, values, frozen = stim.t_ns, stim.values, stim.frozen
    return t[~frozen], values[~frozen]


def open_trace(scn: sc.Scenario, out_dir: Path, name: str, vehicle: VehicleConfig,
               profile: RiderProfile, *, live_url: str | None = None) -> TraceWriter:
    """The streaming Rerun trace of a run, ``out_dir/trace.rrd``; with ``live_url`` a
    :class:`~hil.outputs.live.LiveTrace` (same methods) that also streams to that viewer."""
    from hil.outputs.trace import TraceWriter  # the Rerun SDK only when tracing
    from hil.outputs.trace_layout import CourseMarker
    if live_url is not None:
        from hil.outputs.live import LiveTrace
        return LiveTrace(out_dir / "trace.rrd", live_url, scenario_name=name,  # type: ignore[return-value]
                         vehicle=vehicle, profile=profile, adc_channels=vehicle.channels,
                         course_markers=[CourseMarker(m.x_m, m.y_m, m.name) for m in scn.markers])
    return TraceWriter(out_dir / "trace.rrd", scenario_name=name, vehicle=vehicle,
                       profile=profile, adc_channels=vehicle.channels,
                       course_markers=[CourseMarker(m.x_m, m.y_m, m.name) for m in scn.markers])


def finish_result(scn: sc.Scenario, name: str, profile: RiderProfile, signals: Signals | None,
                  checks: list[CheckResult], rig: Rig, out_dir: Path,
                  trace: TraceWriter | None, can_log: Path | None, *, duration_s: float,
                  wall_s: float, judge: RunJudge | None = None,
                  events: list[Event] | None = None) -> ScenarioResult:
    """A finished run's result: failed checks become violation events, the trace (if
    any) is closed with them and the CAN statistics, then metrics and outputs.
    ``duration_s``: the run time covered (s); ``wall_s``: the wall time it took (s).
    A streamed run gives its ``judge`` and ``events`` (``signals`` None); a table in
    memory (``hil bench``) is judged here in one pass."""
    if judge is None:
        assert signals is not None
        judge = make_judge(scn, scn.resolved.vehicle, profile, tuple(signals.columns),
                           RunOptions())
        judge.feed(signals.columns)
    if events is None:
        assert signals is not None
        events = signals.events
    events.extend(violation_event(c) for c in checks if not c.passed and c.t_s is not None)
    if trace is not None:
        close_trace(trace, rig, events, send_pending=signals is not None)
    metrics: Metrics = judge.metric_values()
    metrics["real_time_factor"] = round(duration_s / wall_s, 2) if wall_s > 0 else None
    metrics["command_sha256"] = stream_digest(judge.golden)  # the golden stream's digest
    outputs = {"signals": str(out_dir / "signals.csv")}
    if can_log is not None:
        outputs["can_log"] = str(can_log)
    if trace is not None:
        outputs["trace"] = str(out_dir / "trace.rrd")
    if scn.calibrate is not None:
        outputs["profile"] = str(out_dir / "profile.yaml")
    return ScenarioResult.from_checks(
        name, str(scn.resolved.file), checks, expected_verdict=scn.expected_verdict,
        expected_failures=scn.expected_failure_checks,
        metrics=metrics, outputs=outputs, duration_s=duration_s, wall_time_s=round(wall_s, 3),
        faults=fault_records(events))




def close_trace(trace: TraceWriter, rig: Rig, signals: Signals | Sequence[Event], *,
                send_pending: bool = True) -> None:
    """Send the last rows (``send_pending``: the trace is the recorder's ``on_chunk``,
    not a sink that :meth:`~hil.record.signals.SignalRecorder.flush` served), the events and
    the CAN statistics, then close (footer)."""
    events = signals.events if isinstance(signals, Signals) else signals
    try:
        if send_pending:
            trace.write_chunk(rig.recorder.pending_chunk())
        trace.write_events(events)
        if rig.frame_stats is not None:
            trace.write_frame_stats(rig.frame_stats)
    finally:
        trace.close()


def scenario_checks(scn: sc.Scenario, vehicle: VehicleConfig, signals: Signals, sched: Scheduler,
                    opts: RunOptions) -> list[CheckResult]:
    """The always-on checks, course checks, expectations and golden check of a table in
    memory (``hil bench``), in one pass. ``vehicle`` is the one that ran (the bench's
    has scaled limits); the checks judge against the scenario's ``checks_vehicle``
    when it names one, else against it."""
    judge = make_judge(scn, vehicle, None, tuple(signals.columns), opts)
    judge.feed(signals.columns)
    return judge.verdicts(signals.events, sched)


def run_scenario_file(path: str | Path, out_dir: Path, opts: RunOptions) -> ScenarioResult:
    """Load and run one scenario file; problems become an ``error`` result."""
    p = Path(path)
    t0 = time.perf_counter()
    try:
        scn = load_scenario(p)
    except QoloError as err:
        return ScenarioResult(name=p.stem, file=str(p), verdict="error", error=str(err))
    try:
        return run_scenario(scn, out_dir, opts)
    except KeyboardInterrupt:
        raise
    except QoloError as err:
        return ScenarioResult(name=scn.name or p.stem, file=str(p), verdict="error",
                              expected_verdict=scn.expected_verdict, error=str(err),
                              wall_time_s=round(time.perf_counter() - t0, 3))
    except Exception:  # noqa: BLE001 - a crashing scenario must not stop the suite
        return ScenarioResult(name=scn.name or p.stem, file=str(p), verdict="error",
                              expected_verdict=scn.expected_verdict,
                              error=traceback.format_exc(),
                              wall_time_s=round(time.perf_counter() - t0, 3))
