"""Process mode's run and result: observe a scenario, judge it, write its outputs.

:func:`observe_process` runs one scenario against ``qolo-controller`` (the bench
side: :class:`~hil.dut.process.observation.ProcessRun`); :func:`process_checks`
judges the observed table; :func:`finish_process_result` writes the trace and
makes the result; :func:`run_scenario_process` is ``hil run --dut process``.
"""

from __future__ import annotations

import functools
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from firmware_bridge.calibration import write_profile
from firmware_bridge.config import CanConfig, RiderProfile, VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.checks.always_on import run_checks
from hil.checks.base import CheckContext, reaction_bound_s
from hil.checks.bench import BenchParams
from hil.checks.expectations import evaluate
from hil.checks.latency import check_sample_to_command, intent_changes
from hil.checks.metrics import metrics_from_columns
from hil.checks.observed_cycle import observed_cycle_check, program_realtime, send_spread_check
from hil.checks.rules.link import bench_cut_windows
from hil.dut.drive_frames import drive_frames
from hil.dut.process.freeze import freeze_check
from hil.dut.process.observation import ProcessRun
from hil.dut.process.setup import (
    DUT_RT_PRIORITY,
    RT_PRIORITY,
    UDP_PORTS,
    DutSetup,
    external_program_unsupported,
    external_unsupported,
    free_udp_port,
    fresh_group,
    process_unsupported,
    realtime_priority,
    stop_within_s,
    write_vehicle_file,
)
from hil.dut.process.table import tick_gap_s
from hil.dut.process.trace import write_observed_trace
from hil.outputs.report import ScenarioResult, fault_records
from hil.record.results import CheckResult, InjectedFault
from hil.record.signals import Signals, violation_event
from hil.scenario import schema as sc
from hil.scenario.profile import scenario_profile
from hil.scenario.stimulus import build_stimulus


@dataclass
class ObservedRun:
    """One finished process run: what was observed, and the program's record."""

    name: str
    vehicle: VehicleConfig
    profile: RiderProfile
    signals: Signals          # the table the checks judge (no unobservable columns)
    full: Signals             # the table of signals.csv and the trace
    run: ProcessRun
    wall_s: float
    cfg: CanConfig
    can_log_path: Path | None
    controller_log: Path
    #: per row of ``signals``, s from the tick's first command frame to its last
    send_spread_s: np.ndarray
    #: the program was started by the user (``hil bench --stimulus dac``), not the bench
    external_program: bool = False

    @functools.cached_property
    def realtime(self) -> dict[str, str]:
        """What each side got of its real-time set-up: the bench's loop (SCHED_FIFO
        :data:`~hil.dut.process.setup.RT_PRIORITY`, where permitted) and the program
        (``--rt-priority`` :data:`~hil.dut.process.setup.DUT_RT_PRIORITY`, as its log
        says, read once; a program the user started is not the bench's to know)."""
        program = ("external (started by the user): see its own log" if self.external_program
                   else program_realtime(self.controller_log))
        return {"bench": f"sched_fifo={self.run.bench_realtime}", "program": program}

    @property
    def frames(self) -> list[can.Message]:
        """Every frame the bench received on the bus (receive timestamps)."""
        return self.run.frames

    @property
    def t0_real(self) -> float | None:
        """The receive time of the controller's first frame (run time 0), or None."""
        return self.run.t0_real


def observe_process(scn: sc.Scenario, out_dir: Path, setup: DutSetup | None = None, *,
                    seed: int | None = None,
                    can_log_suffix: str | None = ".blf") -> ObservedRun:
    """Run ``scn`` against ``qolo-controller`` as a subprocess on ``setup``'s bus;
    writes ``signals.csv``, ``controller.log`` and the CAN log under ``out_dir``.

    Raises:
        ConfigError: the scenario cannot run in process mode (one line).
    """
    setup = setup or DutSetup()
    why = process_unsupported(scn, setup.stimulus)
    if why is None and not setup.simulate_drives:
        why = external_unsupported(scn)
    if why is None and setup.external_program:
        why = external_program_unsupported(scn)
    if why is not None:
        raise ConfigError(str(scn.resolved.file), "", why)
    res = scn.resolved
    vehicle = setup.vehicle or res.vehicle
    vehicle_path = setup.vehicle_path or res.vehicle_path
    if setup.vehicle_path is None and scn.limits_scale != 1.0:
        # the program runs the scenario's limits, as every mode does: its scaled vehicle
        out_dir.mkdir(parents=True, exist_ok=True)
        vehicle_path = write_vehicle_file(vehicle, out_dir / "dut_vehicle.yaml")
    name = scn.name or res.file.stem
    seed = scn.seed if seed is None else seed
    rng = np.random.default_rng(seed)
    rng_cal, rng_stim, rng_sim = rng.spawn(3)
    out_dir.mkdir(parents=True, exist_ok=True)
    profile = scenario_profile(scn, out_dir, rng_cal)
    profile_path = out_dir / "dut_profile.yaml"
    write_profile(profile, profile_path)
    stim = build_stimulus(scn, vehicle, profile, rng_stim)
    inject_port = free_udp_port()
    chain = sink = None
    if setup.external_program:   # hil bench --stimulus dac: the bench's DAC, the user's program
        from hil.dut.pins.sink import DacSink

        sink = DacSink.open(vehicle, setup.params.stimulus, str(vehicle_path))
    elif setup.stimulus == "dac":
        from hil.dut.pins.chain import DacChain

        chain = DacChain(vehicle, setup.params.stimulus, str(vehicle_path))
    adc_args = (["--adc", "ads1256"] if chain is not None else
                ["--adc", "inject", "--adc-address", f"127.0.0.1:{inject_port}"])
    cfg = setup.bus
    if cfg is None:
        cfg = CanConfig(interface="udp_multicast", channel=fresh_group(), bitrate=vehicle.can.bitrate,
                        options={"port": int(np.random.default_rng().integers(*UDP_PORTS))})
    can_log_path = None if can_log_suffix is None else out_dir / f"can{can_log_suffix}"
    cmd = [sys.executable, "-m", "firmware_bridge", "--vehicle", str(vehicle_path),
           "--profile", str(profile_path), *adc_args, "--interface", cfg.interface,
           "--channel", str(cfg.channel), "--bitrate", str(cfg.bitrate),
           *[a for k, x in cfg.options.items() for a in ("--can-option", f"{k}={x}")],
           "--rt-priority", str(DUT_RT_PRIORITY), "--log-format", "json",
           "--record-dir", str(out_dir / "recordings")]
    wall0 = time.perf_counter()
    run = ProcessRun(vehicle, scn, cfg, stim, rng_sim, inject_port, can_log_path,
               simulate_drives=setup.simulate_drives, should_stop=setup.should_stop,
               linger_s=setup.linger_s, params=setup.params, chain=chain, sink=sink)
    try:
        with realtime_priority(RT_PRIORITY) as got:
            run.bench_realtime = got
            run.execute(None if setup.external_program else cmd, out_dir / "controller.log")
    finally:
        run.close()
    wall_s = time.perf_counter() - wall0
    signals, full, spread = run.signals()
    full.write_csv(out_dir / "signals.csv")
    if run.pins_table is not None:
        from hil.dut.pins.chain import write_pins_csv

        write_pins_csv(run.pins_table, tuple(vehicle.channels), out_dir / "pins.csv")
    return ObservedRun(name, vehicle, profile, signals, full, run, wall_s, cfg, can_log_path,
                       out_dir / "controller.log", spread, setup.external_program)


def process_checks(scn: sc.Scenario, obs: ObservedRun,
                   judge: VehicleConfig | None = None) -> list[CheckResult]:
    """The always-on checks and the scenario's expectations over the observed table,
    judged against ``judge`` (default: the scenario's ``checks_vehicle`` or the vehicle
    that ran), with the run's delivery tolerance (the bench config's observation);
    ``cycle.jitter`` from the command frames' receive times and ``cycle.send_spread``
    (:mod:`hil.checks.observed_cycle`, the vehicle that ran); ``latency.sample_to_command``
    (:mod:`hil.checks.latency`); ``dut.started`` (first) and the SIGKILL scenario's
    ``dut.drive_watchdog``."""
    judge = judge or scn.resolved.checks_vehicle or obs.vehicle
    seen = obs.run.params.observation
    faults = [InjectedFault(f.t_s, f.until_s, f.kind, reaction_bound_s(f.kind, judge))
              for f in scn.faults]
    cmd_error = drive_frames(obs.vehicle).command_error()
    killed = obs.run.killed_t_s   # the bench's SIGKILL, when it was sent (dut_kill_s)
    ctx = CheckContext.from_vehicle(judge, faults, time_tolerance_s=seen.delivery_tolerance_s,
                                    stopping=obs.run.params.stopping, cmd_error=cmd_error,
                                    bench_cuts_s=() if killed is None else (killed,))
    # first: when the program never came up, this says why (nothing else can be judged)
    checks = [_started_check(obs.run), *run_checks(obs.signals, ctx)]
    # the period as the bus shows it (the program's loop statistics are not on the bus)
    checks.append(observed_cycle_check(obs.signals, obs.vehicle, obs.controller_log,
                                       obs.run.params))
    checks.append(send_spread_check(obs.signals, obs.send_spread_s,
                                    tick_gap_s(obs.vehicle, seen.delivery_tolerance_s),
                                    bench_cut_windows(ctx)))
    checks.append(sample_latency_check(obs, judge, cmd_error[:2]))
    v_err, w_err, wheel_err = cmd_error   # the commands' rounding on the bus
    slack = {"v_cmd_mps": v_err, "omega_cmd_radps": w_err, "wheel_left_cmd_radps": wheel_err,
             "wheel_right_cmd_radps": wheel_err}
    # a deadline of the scenario's judged as the always-on checks' reaction bounds are:
    # give or take the delivery tolerance of a table observed on the bus
    checks += evaluate(scn.expect, obs.signals, slack, seen.delivery_tolerance_s)
    if scn.dut_kill_s is not None:
        checks.append(_drive_watchdog_check(obs.run, obs.vehicle))
    if obs.run.stop_sent_t_s is not None:
        checks.append(_stopped_check(obs.run))
    if obs.run.chain is not None:
        from hil.dut.pins.faults import pin_stop_checks

        checks += pin_stop_checks(scn, obs.signals.events, obs.vehicle,
                                  obs.run.params.stimulus, seen.delivery_tolerance_s,
                                  obs.run.watchdog_t_s)
    if obs.run.freeze is not None:
        r = obs.run
        checks.append(freeze_check(r.frozen_t_s, r.resumed_t_s, r.drives_idle_t_s,
                                   obs.frames, obs.t0_real, obs.signals.events, obs.vehicle,
                                   r.params))
    return checks


def sample_latency_check(obs: ObservedRun, judge: VehicleConfig,
                         error: tuple[float, float]) -> CheckResult:
    """``latency.sample_to_command`` (:mod:`hil.checks.latency`): the samples as the bench
    sent them (its send times; with ``--stimulus dac`` the scans the program's driver
    completed, :func:`hil.dut.pins.chain.scans`), the commands as the bus showed them
    (receive stamps, as the protocol rounds them: ``error``, v m/s and ω rad/s of its
    ``command_error``), against ``judge``'s bound."""
    run = obs.run
    if run.pins_table is not None:   # --stimulus dac: the samples as the ADC took them
        from hil.dut.pins.chain import scans

        t_s, values = scans(run.pins_table, len(obs.vehicle.channels))
        changes = intent_changes(t_s, values, obs.vehicle, obs.profile)
        return check_sample_to_command(obs.signals, changes, judge, error)[0]
    values = np.asarray(run.stim.values, dtype=np.float64)[np.asarray(run.sent_idx, dtype=np.int64)]
    changes = intent_changes(np.asarray(run.sent_t_s), values.reshape(-1, values.shape[-1]),
                             obs.vehicle, obs.profile)
    return check_sample_to_command(obs.signals, changes, judge, error)[0]


def finish_process_result(scn: sc.Scenario, obs: ObservedRun, out_dir: Path,
                          checks: list[CheckResult], *, trace: bool = True) -> ScenarioResult:
    """The result of an observed run: failed checks become violation events, the trace
    (``trace``) is written with them, then metrics (``metrics.dut``: the program's
    record) and outputs."""
    obs.signals.events.extend(violation_event(c) for c in checks
                              if not c.passed and c.t_s is not None)
    metrics: dict[str, Any] = dict(metrics_from_columns(obs.full.columns,
                                                        p_max=obs.profile.p_max).as_dict())
    wall_s = obs.wall_s
    metrics["real_time_factor"] = round(scn.duration_s / wall_s, 2) if wall_s > 0 else None
    metrics["dut"] = {**obs.run.dut_record(), "realtime": obs.realtime}
    outputs = {"signals": str(out_dir / "signals.csv"),
               "controller_log": str(out_dir / "controller.log")}
    if obs.can_log_path is not None:
        outputs["can_log"] = str(obs.can_log_path)
    if obs.run.pins_table is not None:
        outputs["pins"] = str(out_dir / "pins.csv")
    if trace:
        outputs["trace"] = str(write_observed_trace(
            out_dir / "trace.rrd", obs.full, obs.frames, obs.t0_real, scn=scn, name=obs.name,
            vehicle=obs.vehicle, profile=obs.profile, pins=obs.run.pins_table))
    return ScenarioResult.from_checks(
        obs.name, str(scn.resolved.file), checks, expected_verdict=scn.expected_verdict,
        expected_failures=scn.expected_failure_checks, metrics=metrics, outputs=outputs,
        duration_s=scn.duration_s, wall_time_s=round(wall_s, 3),
        faults=fault_records(obs.signals.events))


def run_scenario_process(scn: sc.Scenario, out_dir: Path, *, seed: int | None = None,
                         can_log_suffix: str | None = ".blf", trace: bool = True,
                         params: BenchParams | None = None,
                         stimulus: str = "inject") -> ScenarioResult:
    """``hil run --dut process``: ``scn`` against ``qolo-controller`` as a subprocess on a
    bus of its own, the drives simulated here; outputs under ``out_dir`` (``trace``: also
    ``trace.rrd``, written after the run from the observed table); ``params``: the
    bench config (``--bench-config``; None: its defaults); ``stimulus``: ``inject`` or
    ``dac`` (:class:`~hil.dut.process.setup.DutSetup`).

    Raises:
        ConfigError: the scenario cannot run in process mode (one line).
    """
    setup = DutSetup(params=params or BenchParams(), stimulus=stimulus)
    obs = observe_process(scn, out_dir, setup, seed=seed, can_log_suffix=can_log_suffix)
    return finish_process_result(scn, obs, out_dir, process_checks(scn, obs), trace=trace)


def _started_check(run: ProcessRun) -> CheckResult:
    """``dut.started``: the program's first frame on the bus came within the bench
    config's ``observation.program_start_timeout_s`` of its start (value: that delay, s)."""
    name = "dut.started"
    bound = run.params.observation.program_start_timeout_s
    if run.start_s is None:
        why = run.events[0][1] if run.events else "the controller sent no frame"
        return CheckResult(name, "fail", why, 0.0, None, bound)
    return CheckResult(name, "pass", f"first frame {run.start_s:.3f} s after the program "
                       f"was started (at most {bound:g} s: observation.program_start_timeout_s)",
                       0.0, run.start_s, bound)


def _stopped_check(run: ProcessRun) -> CheckResult:
    """``dut.stopped``: after the end's SIGTERM (the bench's stop, to a program still
    running) the program exited 0 by itself within :func:`stop_within_s` (value: SIGTERM
    to exit, s); killed by the bench past it, or another exit code, fails."""
    name = "dut.stopped"
    bound = stop_within_s(run.vehicle, run.params)
    t, took, code = run.stop_sent_t_s or 0.0, run.stop_exit_s, run.exit_code
    if run.stop_killed:
        return CheckResult(name, "fail", f"SIGTERM at t = {t:.3f} s: still running {bound:g} s "
                           "later (observation.program_stop_timeout_s + "
                           "recorder.close_timeout_s): killed by the bench", t, took, bound)
    ok = code == 0
    return CheckResult(name, "pass" if ok else "fail",
                       f"SIGTERM at t = {t:.3f} s: exited with code {code} {took or 0.0:.3f} s "
                       f"later (0 wanted, within {bound:g} s)", t, took, bound)


def _drive_watchdog_check(run: ProcessRun, vehicle: VehicleConfig) -> CheckResult:
    """``dut.drive_watchdog``: after SIGKILL, both drives IDLE by their own command
    watchdog within ``drive.command_watchdog_s`` + two motion ticks (the command in
    flight, the drive tick that sees its absence) + the delivery tolerance."""
    name = "dut.drive_watchdog"
    bound = (vehicle.drive.command_watchdog_s + 2.0 / vehicle.motion.rate_hz
             + run.params.observation.delivery_tolerance_s)
    if run.killed_t_s is None:
        return CheckResult(name, "fail", "the controller was not killed (it ended first)")
    if run.drives_idle_t_s is None:
        return CheckResult(name, "fail", f"controller killed at t = {run.killed_t_s:.4f} s: "
                           "the drives were not IDLE by the end", run.killed_t_s, None, bound)
    lat = run.drives_idle_t_s - run.killed_t_s
    ok = lat <= bound
    return CheckResult(name, "pass" if ok else "fail",
                       f"controller killed at t = {run.killed_t_s:.4f} s, both drives IDLE "
                       f"{lat:.4f} s later ({'<=' if ok else '>'} {bound:.4f} s)",
                       run.killed_t_s, lat, bound)


__all__ = ["ObservedRun", "finish_process_result", "observe_process", "process_checks",
           "run_scenario_process"]
