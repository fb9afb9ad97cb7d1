"""``dut.freeze``: a controller frozen (SIGSTOP) and resumed (SIGCONT), judged from the bus.

While the program is stopped nothing of it runs: the drives (simulated in the bench)
must go IDLE by their own command watchdog within ``drive.command_watchdog_s`` + two
motion ticks + the delivery tolerance of the freeze (as ``dut.drive_watchdog`` after
SIGKILL), and the wheels (the plant: the drives' encoder frames on the bus, as the
observed table has no rows while the program sends nothing; the velocity feedback of
the drive protocol, :mod:`hil.dut.drive_frames`) must stand still
within the coasting bound of :func:`hil.checks.stopping.coasting_bounds` (the drives
hold the last command for their watchdog, then coast). On resume the program has lost
time: its status frames must show a fault latched within two motion ticks and one
status period (plus the delivery tolerance) of the SIGCONT, rather than the program
carrying on. The cause is ``controller_stalled`` (its first step sees the gap), or one
of the drive causes of :data:`STOPPED_DRIVE_CAUSES` when the SIGSTOP fell inside a
step: that step resumes past its stall check with the frames that came in during the
freeze (the drives' own stop) and latches what they say first. Which of the two is a
matter of where the signal landed, not of the program; the stall detection itself is
pinned by the controller's own tests.
The check's value is the time from the freeze to standstill (s), its bound the
coasting bound.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import can

from firmware_bridge.config import VehicleConfig
from firmware_bridge.faults import FaultKind
from hil.checks.bench import BenchParams
from hil.checks.stopping import coasting_bounds
from hil.dut.drive_frames import drive_frames
from hil.record.results import CheckResult
from hil.record.signals import Event

NAME = "dut.freeze"
#: what a step the SIGSTOP interrupted latches on resume: the drives stopped meanwhile
STOPPED_DRIVE_CAUSES = frozenset({FaultKind.DRIVE_ERROR, FaultKind.DRIVE_NOT_RUNNING,
                                  FaultKind.DRIVE_HEARTBEAT_MISSING,
                                  FaultKind.DRIVE_FEEDBACK_MISSING})
RESUME_CAUSES = STOPPED_DRIVE_CAUSES | {FaultKind.CONTROLLER_STALLED}


def standstill_after(frames: Sequence[can.Message], t0_real: float, t0_s: float,
                     vehicle: VehicleConfig) -> tuple[float, float, float] | None:
    """From the drives' velocity feedback frames on the bus (ODrive Get_Encoder_Estimates,
    CiA 402 TPDO1; their receive times less ``t0_real``, s of run time): (forward speed
    m/s at ``t0_s``, time s and distance m from ``t0_s`` to the first frame at
    standstill), or None when the wheels never stand still."""
    geo = vehicle.geometry
    dec = drive_frames(vehicle)
    ids = dec.measured_ids
    wheel = [0.0, 0.0]
    v0: float | None = None
    dist, t_prev, v_prev = 0.0, t0_s, 0.0
    for m in frames:
        side = ids.get(m.arbitration_id)
        if side is None or m.is_remote_frame:
            continue
        meas = dec.measured_radps(side, m.data)
        if meas is None:
            continue
        wheel[side] = meas
        t = m.timestamp - t0_real
        v = abs(0.5 * geo.wheel_radius_m * (wheel[0] + wheel[1]))
        if t < t0_s:
            v_prev = v
            continue
        if v0 is None:
            v0 = v_prev
        dist += v_prev * (t - t_prev)
        t_prev, v_prev = t, v
        if v < vehicle.safety.standstill_v_mps:
            return v0, t - t0_s, dist
    return None


def freeze_check(frozen_t_s: float | None, resumed_t_s: float | None,
                 drives_idle_t_s: float | None, frames: Sequence[can.Message],
                 t0_real: float | None, events: Sequence[Event],
                 vehicle: VehicleConfig, params: BenchParams) -> CheckResult:
    """``dut.freeze`` (module docstring) over an observed run: when the bench sent
    SIGSTOP and SIGCONT (s; None: not sent), when both simulated drives were IDLE (s),
    the frames on the bus (receive times; ``t0_real`` the run's origin on them) and the
    observed events (the status frames' fault causes)."""
    if frozen_t_s is None or resumed_t_s is None:
        return CheckResult(NAME, "fail", "the controller was not frozen and resumed (the run "
                           "ended first)")
    tick = 1.0 / vehicle.motion.rate_hz
    tol = params.observation.delivery_tolerance_s
    wd = vehicle.drive.command_watchdog_s
    idle_bound = wd + 2 * tick + tol
    if drives_idle_t_s is None or drives_idle_t_s - frozen_t_s > idle_bound:
        got = ("never" if drives_idle_t_s is None
               else f"{drives_idle_t_s - frozen_t_s:.4f} s after it")
        return CheckResult(NAME, "fail", f"frozen at t = {frozen_t_s:.4f} s: both drives IDLE "
                           f"{got} (bound {idle_bound:.4f} s)", frozen_t_s, None, idle_bound)
    stop = None if t0_real is None else standstill_after(frames, t0_real, frozen_t_s, vehicle)
    v0 = 0.0 if stop is None else stop[0]
    bound_m, bound_s = coasting_bounds(v0, 0.0, v0, 0.0, wd + tick + 2 * tol,
                                       vehicle.safety.standstill_v_mps,
                                       vehicle.safety.standstill_omega_radps, params.stopping)
    if stop is None or stop[1] > bound_s or stop[2] > bound_m or stop[1] > resumed_t_s - frozen_t_s:
        got = ("not at standstill" if stop is None else
               f"standstill after {stop[1]:.4f} s, {stop[2]:.4f} m")
        return CheckResult(NAME, "fail", f"frozen at t = {frozen_t_s:.4f} s from "
                           f"{v0:.3f} m/s: {got} (bounds {bound_s:.4f} s, {bound_m:.4f} m, "
                           f"before the resume at {resumed_t_s:.4f} s)", frozen_t_s,
                           None if stop is None else stop[1], bound_s)
    latch_bound = 2 * tick + vehicle.status.period_ns / 1e9 + tol
    latched = [e for e in events if e.fault is not None and e.t_s >= resumed_t_s - tol]
    first = latched[0] if latched else None
    if (first is None or first.fault is None or first.fault.kind not in RESUME_CAUSES
            or first.t_s - resumed_t_s > latch_bound):
        got = ("no fault" if first is None or first.fault is None else
               f"{first.fault.kind.name.lower()} {first.t_s - resumed_t_s:.4f} s after it")
        return CheckResult(NAME, "fail", f"resumed at t = {resumed_t_s:.4f} s: {got} "
                           f"(expected controller_stalled, or a stopped drive's cause, "
                           f"within {latch_bound:.4f} s)", resumed_t_s, None, latch_bound)
    cause = first.fault.kind.name.lower()
    if first.fault.kind is not FaultKind.CONTROLLER_STALLED:
        cause += " (the freeze fell inside a step)"
    return CheckResult(
        NAME, "pass", f"frozen at t = {frozen_t_s:.4f} s from {v0:.3f} m/s: drives IDLE "
        f"{drives_idle_t_s - frozen_t_s:.4f} s later (<= {idle_bound:.4f} s), standstill "
        f"after {stop[1]:.4f} s (<= {bound_s:.4f} s), {stop[2]:.4f} m (<= {bound_m:.4f} m); "
        f"resumed at t = {resumed_t_s:.4f} s: {cause} latched "
        f"{max(0.0, first.t_s - resumed_t_s):.4f} s later", frozen_t_s, stop[1],
        bound_s if math.isfinite(bound_s) else None)


__all__ = ["NAME", "RESUME_CAUSES", "STOPPED_DRIVE_CAUSES", "freeze_check", "standstill_after"]
