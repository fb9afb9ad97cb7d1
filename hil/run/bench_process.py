"""``hil bench --dut process``: the shipped program against external drives on the bench's bus.

Per scenario (:func:`run_bench_process_scenario`): ``qolo-controller --adc inject`` is
started as a subprocess on the bench's bus (``--interface/--channel/--can-option``),
running the bench's scaled vehicle (written beside the outputs as ``dut_vehicle.yaml``);
the drives are external (real drives, or ``hil drive-sim`` processes); the scenario's
samples go to the injection port in wall-clock time, and the controller and the
drives are observed only on the bus (:mod:`hil.dut.process`, ``DutSetup(bus=...,
simulate_drives=False)``). Besides the always-on checks and the expectations, the
bench's own checks as far as the bus shows them:

* ``bench.startup.<side>``: the controller asked the drive to run (ODrive closed-loop
  control; CiA 402 enable operation) and the drive then reported it (its heartbeat's
  axis state; its statusword: Operation enabled);
* ``bench.stop_sequence.<side>``: the last commands the drive got were zero velocity,
  then its stop (ODrive IDLE, then nothing; CiA 402 quick stop, then target 0 kept
  alive): the program's controlled stop on SIGTERM;
* ``bench.stop.<side>``: the drive reported itself stopped (ODrive IDLE; CiA 402 a
  disabled power state) within ``stop_confirm_timeout_s`` of that stop command;
* ``bench.heartbeat_rate`` / ``feedback_rate`` / ``alive`` per side, tracking and
  response latency per side, ``bench.error_frames`` (:mod:`hil.checks.bench`);
* ``bench.completed``: the program ran the whole scenario and exited 0.

Not judged (no loop statistics of the program on the bus): ``bench.loop.*``; the
program logs its own loop figures (``controller.log``).

Safety: if the program's stop sequence is not seen for a drive (it crashed, or was
killed), the bench stops both drives itself (ODrive: zero velocity and IDLE; CiA 402:
target 0 with disable voltage in each drive's RPDO1) and says so in the report
(``bench.fallback_stop``); the check still fails.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import can

from firmware_bridge.can import make_drive_protocol
from firmware_bridge.can.bus import open_bus
from firmware_bridge.errors import CanLinkError, QoloError
from firmware_bridge.rt import StopRequest
from hil.checks import bench as bc
from hil.dut.bus_observer import DriveTraffic, drive_traffic
from hil.dut.drive_frames import RUN, RUNNING, STOP, STOPPED, VEL, drive_frames
from hil.dut.process import (
    DutSetup,
    ObservedRun,
    finish_process_result,
    observe_process,
    process_checks,
    write_vehicle_file,
)
from hil.outputs.report import ScenarioResult
from hil.record.results import CheckResult
from hil.run.bench_session import BenchOptions, BenchOutcome, BenchSection, run_session
from hil.run.suite import SuiteEntry

NS_PER_S = 1_000_000_000


def _who(side: str, tr: DriveTraffic) -> str:
    return f"drive {side} (node {tr.node_id})"


def startup_checks(traffic: dict[str, DriveTraffic]) -> list[CheckResult]:
    """``bench.startup.<side>``: the controller asked the drive to run (ODrive
    closed-loop control, CiA 402 enable operation), then the drive reported it running
    (its heartbeat's axis state, its statusword; times in run s)."""
    out = []
    for side, tr in traffic.items():
        w = tr.words
        asked = next((t for t, what, _ in tr.commands if what == RUN), None)
        seen = None if asked is None else next(
            (t for t, st in tr.reports if t >= asked and st == RUNNING), None)
        if asked is None:
            detail = f"{_who(side, tr)}: the controller never asked for {w.run}"
        elif seen is None:
            detail = (f"{_who(side, tr)}: {w.run} asked at t = {asked:.3f} s, "
                      f"no {w.report} reported it")
        else:
            detail = (f"{_who(side, tr)}: {w.run} asked at t = {asked:.3f} s, "
                      f"reported at {seen:.3f} s")
        out.append(bc.make_check(f"bench.startup.{side}", seen is not None, detail, asked))
    return out


def stop_sequence(tr: DriveTraffic) -> tuple[bool, float | None, str]:
    """(the last commands to the drive are zero velocity then its stop command, and after
    it nothing, or only zero velocity where the protocol keeps the drive's command
    alive (CiA 402), the time of that stop command in run s or None, the evidence)."""
    cmds, w = tr.commands, tr.words
    if not cmds:
        return False, None, "no command was sent to it"
    k = max((i for i, (_, what, _) in enumerate(cmds) if what != VEL), default=None)
    if k is None or cmds[k][1] != STOP:
        if k is None:
            return False, None, f"no {w.stop} was sent to it (only {w.vel})"
        t_k, _, code = cmds[k]
        return False, None, (f"the last state command was code {int(code)} at t = "
                             f"{t_k:.3f} s, not {w.stop}")
    t_stop = cmds[k][0]
    after = [(t, v) for t, _, v in cmds[k + 1:]]
    moving = next(((t, v) for t, v in after if v != 0.0), None)
    if after and (not w.keep_alive or moving is not None):
        t, v = moving or after[0]
        return False, t_stop, (f"{w.stop} at t = {t_stop:.3f} s, then {w.vel} {v:g} {w.unit} "
                               f"at {t:.3f} s")
    vels = [(t, v) for t, what, v in cmds[:k + 1] if what == VEL]
    if not vels or vels[-1][1] != 0.0:
        got = "none" if not vels else f"{vels[-1][1]:g} {w.unit} at t = {vels[-1][0]:.3f} s"
        return False, t_stop, f"{w.stop} at t = {t_stop:.3f} s, but the last velocity was {got}"
    kept = f", then zero kept alive ({len(after)} frames)" if after else ""
    return True, t_stop, (f"zero velocity at t = {vels[-1][0]:.3f} s, then {w.stop} at "
                          f"{t_stop:.3f} s (last commands{kept})")


def stop_checks(traffic: dict[str, DriveTraffic], params: bc.BenchParams
                ) -> tuple[list[CheckResult], dict[str, float | None], bool]:
    """``bench.stop_sequence.<side>`` and ``bench.stop.<side>`` (the drive reports itself
    stopped, its heartbeat IDLE or its statusword disabled, within
    ``stop_confirm_timeout_s`` of the stop command); the seconds each took (None: never);
    whether every drive got the sequence."""
    out: list[CheckResult] = []
    confirm: dict[str, float | None] = {}
    all_ok = True
    for side, tr in traffic.items():
        ok, t_stop, detail = stop_sequence(tr)
        all_ok &= ok
        out.append(bc.make_check(f"bench.stop_sequence.{side}", ok, f"{_who(side, tr)}: "
                                 f"{detail}", t_stop))
        confirm[side] = None
        if t_stop is not None:
            seen = next((t for t, st in tr.reports if t > t_stop and st == STOPPED), None)
            if seen is not None and seen - t_stop <= params.stop_confirm_timeout_s:
                confirm[side] = seen - t_stop
    out += bc.check_stop(confirm, {s: tr.node_id for s, tr in traffic.items()}, params)
    return out, confirm, all_ok


def _fallback_stop(obs: ObservedRun) -> str:
    """Both drives stopped by the bench (the program's own stop was not seen): ODrive
    zero velocity and IDLE (the controller's own stop frames); CiA 402 target 0 with
    disable voltage in each drive's RPDO1 (the program started them, so they take it;
    the bench's master never did, so the protocol's own stop would send nothing). What
    was done."""
    try:
        bus = open_bus(obs.cfg)
    except (CanLinkError, QoloError, OSError) as err:
        return f"could not open the bus to stop the drives: {err}"
    try:
        frames = drive_frames(obs.vehicle).stop_frames()
        if frames is not None:
            for m in frames:
                bus.send(m)
            return "target 0 with disable voltage sent to both drives (RPDO1) by the bench"
        make_drive_protocol(obs.vehicle, bus).stop(time.monotonic_ns())
        return "zero velocity and IDLE sent to both drives by the bench"
    except (CanLinkError, can.CanError) as err:
        return f"the bench's stop frames could not be sent: {err}"
    finally:
        with contextlib.suppress(Exception):
            bus.shutdown()


def run_bench_process_scenario(entry: SuiteEntry, out_dir: Path, opts: BenchOptions,
                               stop: StopRequest
                               ) -> tuple[ScenarioResult, BenchSection, str | None]:
    """One scenario against ``qolo-controller`` and the external drives; returns (result,
    bench section, abort message or None: the program exited non-zero, e.g. a drive did
    not come up)."""
    scn, params = entry.scenario, opts.params
    external = opts.stimulus == "dac"
    vpath = write_vehicle_file(opts.vehicle, out_dir / "dut_vehicle.yaml")
    setup = DutSetup(bus=opts.can_cfg, simulate_drives=False, vehicle=opts.vehicle,
                     vehicle_path=vpath, should_stop=lambda: stop.requested,
                     linger_s=params.stop_confirm_timeout_s, params=params,
                     stimulus=opts.stimulus, external_program=external)
    suffix = opts.can_log_suffix
    obs = observe_process(scn, out_dir, setup, can_log_suffix=suffix)
    t0 = obs.t0_real if obs.t0_real is not None else 0.0
    traffic = drive_traffic(obs.frames, obs.vehicle, t0)
    checks = process_checks(scn, obs)
    confirm: dict[str, float | None] = dict.fromkeys(traffic)
    stopped = True
    if not external:   # a program the user started was up before, and goes on after
        checks += startup_checks(traffic)
        stops, confirm, stopped = stop_checks(traffic, params)
        checks += stops
    record = obs.run.dut_record()
    t = obs.signals.columns["t_s"]
    run_s = float(t[-1]) if len(t) else 0.0
    tap = bc.DriveFrameTap(node_ids={s: tr.node_id for s, tr in traffic.items()})
    tap.heartbeats = {s: list(tr.heartbeats) for s, tr in traffic.items()}
    tap.encoders = {s: list(tr.encoders) for s, tr in traffic.items()}
    link, drives = bc.check_link(tap, obs.vehicle, run_s, params)
    checks += link
    rate = obs.vehicle.motion.rate_hz
    for side in bc.SIDES:
        tr_c, tr_fig = bc.check_tracking(obs.signals, side, params, rate)
        la_c, la_fig = bc.check_latency(obs.signals, side, params, rate)
        checks += [tr_c, la_c]
        drives[side].update(tracking=tr_fig, latency=la_fig, stop_idle_after_s=confirm[side])
    checks.append(bc.check_error_frames(sum(m.is_error_frame for m in obs.frames)))
    early = obs.run.stopped_early_t_s
    code = record["exit_code"]
    stuck = bool(record["killed_after_stop"])   # still running past the stop bound
    silent = _status_silent_at_end(obs, scn.duration_s) if external else None
    if external:
        failed = silent is not None
        completed = early is None and not failed
    else:
        failed = code != 0 or record["died"]
        completed = early is None and not failed and code == 0
    if early is not None:
        reason = f"interrupted (bench stop at t = {early:.3f} s)"
    elif silent is not None:
        reason = silent
    elif stuck:
        reason = next(c.detail for c in checks if c.name == "dut.stopped")
    elif failed:
        reason = f"the controller exited with code {code}"
    else:
        reason = "completed"
    checks.append(bc.make_check("bench.completed", completed,
                                f"{reason}: ran {run_s:.3f} s of {scn.duration_s:g} s", run_s))
    bench: BenchSection = {
        "dut": "process", "limits_scale": opts.limits_scale,
        "limits": opts.vehicle.limits.model_dump(),
        "bus": {"interface": obs.cfg.interface, "channel": str(obs.cfg.channel),
                "bitrate": obs.cfg.bitrate, "options": dict(obs.cfg.options)},
        "realtime": dict(obs.realtime), "params": params.model_dump(), "drives": drives,
        "ended": {"reason": reason, "t_s": run_s, "exit_code": code},
    }
    if not stopped:
        bench["fallback_stop"] = _fallback_stop(obs)
    if external:
        bench["program"] = ("external (started by the user, --adc ads1256); the stimulus "
                            "through the bench's DAC; start-up and stop not judged")
    result = finish_process_result(scn, obs, out_dir, checks, trace=opts.trace)
    abort = None
    if early is None and failed:
        abort = (f"the controller: {reason}" if external else
                 f"{reason}: {_last_error(out_dir / 'controller.log', any_level=stuck)}")
    return result, bench, abort


def _status_silent_at_end(obs: ObservedRun, duration_s: float) -> str | None:
    """A program the bench did not start: why it is not seen running to the scenario's
    end (no status frame within two status periods of it), or None."""
    from firmware_bridge.can.status import STATUS_FRAME_ID

    if obs.t0_real is None:
        return "no status frame of the controller seen"
    last = max(m.timestamp for m in obs.frames if m.arbitration_id == STATUS_FRAME_ID)
    margin_s = 2 * obs.vehicle.status.period_ns / NS_PER_S
    if last - obs.t0_real < duration_s - margin_s:
        return (f"its last status frame came at t = {last - obs.t0_real:.3f} s, before the "
                f"scenario's end ({duration_s:g} s)")
    return None


def _last_error(log_path: Path, *, any_level: bool = False) -> str:
    """The message of the program's last ERROR log line (its JSON log; ``any_level``: its
    last line of any level, with its time), or a pointer to the log."""
    last = f"see {log_path}"
    with contextlib.suppress(OSError):
        for line in log_path.read_text(encoding="utf-8", errors="replace").splitlines():
            with contextlib.suppress(ValueError, TypeError, AttributeError):
                rec = json.loads(line)
                if any_level:
                    last = f"its last log line ({rec.get('time')}): {rec.get('message')}"
                elif rec.get("level") == "ERROR":
                    last = str(rec.get("message"))
    return last


def run_bench_process(entries: list[SuiteEntry], out_dir: Path,
                      opts: BenchOptions) -> BenchOutcome:
    """The scenarios in order until done, interrupted (SIGINT/SIGTERM: the program gets
    SIGTERM, its controlled stop) or aborted (the program exited non-zero)."""
    return run_session(entries, out_dir, opts, run_bench_process_scenario,
                       abort_on=(CanLinkError, QoloError),
                       crash_note="the program got SIGTERM, then SIGKILL")


__all__ = ["run_bench_process", "run_bench_process_scenario", "startup_checks",
           "stop_checks", "stop_sequence", "write_vehicle_file"]
