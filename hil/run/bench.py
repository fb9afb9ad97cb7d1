"""``hil bench``: scenarios in wall-clock time against the drives on a real bus.

The same rig as ``hil run`` (:class:`~hil.dut.rig.Rig`, ``simulate_drives=False``),
the same always-on checks, expectations, reports, ``signals.csv``, CAN log and
trace, plus the real-hardware checks of :mod:`hil.checks.bench`. Safety first:

* the limits are those of :func:`~hil.run.bench_session.scaled_vehicle` (25 % by default, never above
  100 %), so the checks enforce the scaled limits;
* the drives are brought up before the scenario clock starts
  (:func:`~hil.run.bench_drives.start_drives`, zero velocity fed all along); one that does not come
  up aborts the session with the start sequence's message;
* SIGINT / SIGTERM (:class:`~firmware_bridge.rt.StopRequest`) trip the controller: a controlled stop
  at the emergency decelerations, then zero velocity and IDLE; a second signal
  stops at once. Any exception, too, ends in zero velocity and IDLE to every
  drive (:func:`~hil.run.bench_drives.stop_and_confirm`, then :meth:`Rig.shutdown`) before the report;
* a drive or link fault (a drive in error, silent, a CAN failure) ends the
  scenario once the controlled stop is done (plus ``fault_tail_s``) and fails it.

Time base: the drive start-up runs at negative run time (it ends at 0, where the
scenario starts), so the CAN log is monotonic; its first frame is at
``-startup.can_log_offset_s``.
"""

from __future__ import annotations

import time
from pathlib import Path

from firmware_bridge.can.protocol import DriveSide, StartupPhase, StartupStatus
from firmware_bridge.clock import WallClock
from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.rt import SlackGc, StopRequest, gc_paused
from firmware_bridge.scheduler import Scheduler
from hil.checks import bench as bc
from hil.checks.latency import NAME, check_sample_to_command, intent_changes
from hil.dut.rig import Rig
from hil.outputs.report import ScenarioResult
from hil.record.results import CheckResult
from hil.record.signals import Signals
from hil.run.bench_drives import Monitor, start_drives, stop_and_confirm
from hil.run.bench_session import (
    BenchOptions,
    BenchOutcome,
    BenchSection,
    EndedRecord,
    run_session,
)
from hil.run.runner import (
    RunOptions,
    close_trace,
    drive_actions,
    finish_result,
    open_trace,
    prepare_inputs,
    scenario_checks,
    stimulus_samples,
)
from hil.run.suite import SuiteEntry
from hil.scenario import faults as sf
from hil.scenario import schema as sc

NS_PER_S = 1_000_000_000


def run_bench_scenario(entry: SuiteEntry, out_dir: Path, opts: BenchOptions,
                       stop: StopRequest) -> tuple[ScenarioResult, BenchSection, str | None]:
    """Run one scenario against the drives; returns (result, bench section, abort
    message or None). The drives get zero velocity and IDLE whatever happens.

    Raises:
        KeyboardInterrupt: a second stop signal (after the drives were stopped).
        CanLinkError: the bus cannot be opened.
    """
    scn, vehicle, params = entry.scenario, opts.vehicle, opts.params
    name = scn.name or entry.path.stem
    profile, adc, _ = prepare_inputs(scn, vehicle, out_dir, scn.seed)
    clock = WallClock(vehicle.motion.wall_spin_ns)
    sched = Scheduler(clock)
    tap = bc.DriveFrameTap()
    can_log = out_dir / f"can{opts.can_log_suffix}"
    trace = open_trace(scn, out_dir, name, vehicle, profile,
                       live_url=opts.live_url) if opts.trace else None
    try:
        rig = Rig(vehicle, profile, adc, sched, can_log_path=can_log, simulate_drives=False,
                  can_cfg=opts.can_cfg, frame_tap=tap, frame_stats=trace is not None,
                  on_chunk=trace.write_chunk if trace is not None else None)
    except BaseException:
        if trace is not None:
            trace.close()
        raise
    tap.watch({s.value: rig.drives.cyclic_frame_ids(s) for s in DriveSide},
              {s.value: rig.drives.feedback(s).node_id for s in DriveSide})
    rig.add_actions(drive_actions(rig, scn))
    monitor = Monitor(rig, clock, stop, params, send_failure_injected=any(
        isinstance(f, sf.CanSendFailure) for f in scn.faults))
    rig.after_motion = monitor.after_motion
    slack = SlackGc(clock, (vehicle.motion.rate_hz, vehicle.intent.rate_hz),
                    round(params.gc_min_slack_s * NS_PER_S))
    end_ns = round(scn.duration_s * NS_PER_S)
    wall0 = time.perf_counter()
    status = StartupStatus(StartupPhase.FAILED, "not started")
    startup_s, lead = 0.0, 0
    finished = False
    try:
        with gc_paused():
            status, startup_s, lead = start_drives(rig, stop)
            if status.ready:
                rig.add_tasks()
                from hil.outputs.live import LiveTrace

                if isinstance(trace, LiveTrace):
                    trace.attach(sched, rig.recorder)
                sched.add_task("gc", max(1, round(1.0 / params.gc_period_s)), slack.task,
                               order=99)
                sched.run(until_ns=end_ns)
        finished = True
    finally:
        confirm = stop_and_confirm(rig, clock, params.stop_confirm_timeout_s)
        rig.shutdown(clock.now_ns())
        adc.close()
        signals = rig.recorder.finish()
        signals.write_csv(out_dir / "signals.csv")
        if trace is not None and not (finished and status.ready):
            close_trace(trace, rig, signals)  # crash, abort: keep what was recorded
    wall_s = time.perf_counter() - wall0
    run_s = float(signals.columns["t_s"][-1]) if len(signals.columns["t_s"]) else 0.0
    bench = _bench_section(opts, status, startup_s, lead, slack, rig)
    if not status.ready:
        bench["ended"] = {"reason": "drive start-up failed", "t_s": 0.0,
                          "cause": None if status.cause is None else status.cause.as_dict()}
        res = ScenarioResult(name=name, file=str(entry.path), verdict="error",
                             expected_verdict=scn.expected_verdict,
                             error=f"drive start-up: {status.message}",
                             outputs={"signals": str(out_dir / "signals.csv"),
                                      "can_log": str(can_log)}, wall_time_s=round(wall_s, 3))
        return res, bench, status.message
    checks = scenario_checks(scn, vehicle, signals, sched,
                             RunOptions(realtime=True, bench=params))
    end_checks, bench["ended"] = _end_checks(monitor, run_s, scn.duration_s)
    hw_checks, figures = bc.hardware_checks(signals, vehicle, params, sched, tap, confirm,
                                            rig.drives.counters.rx_error_frames, run_s)
    bench["drives"], bench["loop"] = figures["drives"], figures["loop"]
    extra = [*end_checks, *hw_checks, _latency_check(scn, vehicle, profile, signals)]
    result = finish_result(scn, name, profile, signals, checks + extra, rig, out_dir, trace,
                           can_log, duration_s=run_s, wall_s=wall_s)
    return result, bench, None


def _latency_check(scn: sc.Scenario, vehicle: VehicleConfig, profile: RiderProfile,
                   signals: Signals) -> CheckResult:
    """``latency.sample_to_command`` (:mod:`hil.checks.latency`) of a bench run: the
    scenario's samples at their run times, the commands of the recorded ticks."""
    samples = stimulus_samples(scn, vehicle, profile, scn.seed)
    if samples is None:
        return CheckResult(NAME, "not_run", "could not run: a closed-loop rider's samples "
                           "are made in the loop")
    t_ns, values = samples
    return check_sample_to_command(
        signals, intent_changes(t_ns / NS_PER_S, values, vehicle, profile), vehicle)[0]


def _bench_section(opts: BenchOptions, status: StartupStatus, startup_s: float, lead_ns: int,
                   slack: SlackGc, rig: Rig) -> BenchSection:
    """The run-independent part of a scenario's ``bench`` report section."""
    cfg = opts.can_cfg
    return {
        "limits_scale": opts.limits_scale, "limits": opts.vehicle.limits.model_dump(),
        "bus": {"interface": cfg.interface, "channel": str(cfg.channel),
                "bitrate": cfg.bitrate, "options": dict(cfg.options)},
        "startup": {"ready": status.ready, "message": status.message,
                    "duration_s": startup_s, "can_log_offset_s": lead_ns / NS_PER_S},
        "realtime": {**opts.realtime, "gc": slack.figures()},
        "params": opts.params.model_dump(), "link_counters": rig.drives.counters.as_dict(),
    }


def _end_checks(monitor: Monitor, run_s: float,
                duration_s: float) -> tuple[list[CheckResult], EndedRecord]:
    """``bench.completed`` and ``bench.drive_fault``, and the ``ended`` figures."""
    if monitor.interrupt_t_ns is not None:
        reason = f"interrupted ({monitor.stop.name})"
    elif monitor.ends_run:
        reason = "drive fault"
    else:
        reason = "completed"
    fault_t_s = None if monitor.fault_t_ns is None else monitor.fault_t_ns / NS_PER_S
    cause = monitor.cause
    ended: EndedRecord = {"reason": reason, "cause": None if cause is None else cause.as_dict(),
             "t_s": run_s, "fault_t_s": fault_t_s}
    fault_ok = not (monitor.ends_run and monitor.interrupt_t_ns is None)
    return [bc.make_check("bench.completed", reason == "completed",
                          f"{reason}: ran {run_s:.3f} s of {duration_s:g} s", run_s),
            bc.make_check("bench.drive_fault", fault_ok, "no drive or link fault" if fault_ok
                          else f"{monitor.cause} (controller fault at t = {fault_t_s or 0.0:.3f}"
                          f" s); scenario ended at {run_s:.3f} s", fault_t_s)], ended



def run_bench(entries: list[SuiteEntry], out_dir: Path, opts: BenchOptions) -> BenchOutcome:
    """Run the scenarios in order until done, interrupted (SIGINT/SIGTERM) or aborted
    (a drive did not come up, the bus failed to open, an exception)."""
    return run_session(entries, out_dir, opts, run_bench_scenario)



__all__ = ["run_bench", "run_bench_scenario"]
