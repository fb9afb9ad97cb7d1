"""Checks that only make sense against real (or emulated) drives in wall-clock time.

They complement the always-on checks of :mod:`hil.checks.always_on` (which ``hil bench``
runs too, against the scaled limits). Every parameter is a field of
:class:`BenchParams` (documented defaults, overridable from a YAML file);
every result is a :class:`~hil.checks.always_on.CheckResult` with its evidence.

Checks (name: rule), per drive ``<side>`` in ``left``/``right``:

- ``bench.tracking.<side>``: on every *steady* row (the wheel command and the
  controller state unchanged, within ``tracking_tol_radps``, for the last
  ``tracking_settle_s``), ``|measured - command| <= tracking_tol_radps +
  tracking_tol_frac * |command|``; at most ``tracking_max_out_fraction`` of
  the steady rows may miss it (a lost feedback frame leaves a stale value).
- ``bench.latency.<side>``: for each command step (one steady plateau to the
  next, at least ``step_min_radps`` apart) the measured speed reaches 63 % of
  the step at most ``latency_max_s`` after the command did (the drive's lag:
  CAN transit, its velocity loop and the feedback period; the command's own
  ramp is not counted). ``response_63_s`` (from the command leaving the first
  plateau) is reported as well.
- ``bench.heartbeat_rate.<side>`` / ``bench.feedback_rate.<side>``: the rate of
  received heartbeats (speed feedback) within ``rate_tolerance_frac`` of
  ``1 / drive.heartbeat_period_s`` (``1 / drive.encoder_period_s`` on ODrive,
  ``1 / drive.feedback_period_s`` on CiA 402).
- ``bench.alive.<side>``: the drive was heard until the run ended (last
  heartbeat within ``drive.heartbeat_timeout_s``, last encoder frame within
  ``drive.feedback_timeout_s``); otherwise the report says when it went silent.
- ``bench.stop.<side>``: after the final stop the drive reported it is not
  running (ODrive IDLE, CiA 402 not Operation enabled) within
  ``stop_confirm_timeout_s``.
- ``bench.error_frames``: no CAN error frame received.
- ``bench.loop.overruns``: motion ticks that started after their next deadline
  are at most ``max_overrun_fraction`` of the ticks.
- ``bench.loop.sample_to_frame``: p99 of ADC sample time to both Set_Input_Vel
  frames handed to the bus <= ``sample_to_frame_p99_s`` (None: the vehicle's
  ``safety.stale_sample_s``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from pydantic import BaseModel, ConfigDict, Field

from firmware_bridge.bounds import MAX_MAGNITUDE, MAX_TIMEOUT_S
from firmware_bridge.config import VehicleConfig
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from firmware_bridge.task_stats import LatencyStats, TaskStats
from firmware_bridge.yamlio import load_model
from hil.checks.observation import ObservationParams
from hil.checks.stopping import StoppingParams
from hil.record.results import CheckResult
from hil.record.signals import Signals
from hil.sim.pins.config import StimulusParams

SIDES = ("left", "right")
NS_PER_S = 1_000_000_000
_STEADY_STATES = (int(S.WAIT_NEUTRAL), int(S.READY), int(S.DRIVING))


class BenchParams(BaseModel):
    """Bounds of the bench checks and timings of the bench loop (``--bench-config``).

    Speeds are wheel rad/s, times s, fractions in [0, 1].
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    tracking_settle_s: float = Field(default=0.3, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """a row is steady when the command held still this long (10 drive time constants)"""
    tracking_tol_radps: float = Field(default=0.3, gt=0, le=MAX_MAGNITUDE, allow_inf_nan=False)
    """absolute tracking tolerance (also the band a steady command stays in)"""
    tracking_tol_frac: float = Field(default=0.1, ge=0, le=1, allow_inf_nan=False)
    """relative tracking tolerance, fraction of |command|"""
    tracking_max_out_fraction: float = Field(default=0.02, ge=0, le=1, allow_inf_nan=False)
    """steady rows allowed outside the tolerance (stale feedback after a lost frame)"""
    step_min_radps: float = Field(default=0.5, gt=0, le=MAX_MAGNITUDE, allow_inf_nan=False)
    """a change between plateaus smaller than this is no step (no latency measured)"""
    latency_max_s: float = Field(default=0.15, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """the measured speed reaches 63 % of a step at most this long after the command"""
    rate_tolerance_frac: float = Field(default=0.25, gt=0, lt=1, allow_inf_nan=False)
    """heartbeat and encoder rates within this fraction of the vehicle's periods"""
    max_overrun_fraction: float = Field(default=0.01, ge=0, le=1, allow_inf_nan=False)
    """motion ticks allowed to start after their next deadline"""
    sample_to_frame_p99_s: float | None = Field(
        default=None, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False
    )
    """p99 bound of ADC sample to frames sent; None: vehicle safety.stale_sample_s"""
    fault_tail_s: float = Field(default=0.2, ge=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """after a fault's controlled stop is done, keep recording this long, then end"""
    stop_timeout_s: float = Field(default=1.0, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """a controlled stop not done after this long ends the run anyway"""
    stop_confirm_timeout_s: float = Field(default=0.5, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """after the final stop, wait this long for both drives to report IDLE"""
    gc_period_s: float = Field(default=0.1, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """how often a slack-time generation-0 collection is tried"""
    gc_min_slack_s: float = Field(default=0.001, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """collect only when the next deadline is at least this far away"""
    jitter_bound_ns: int = Field(default=500_000, gt=0, le=1_000_000_000)
    """wall clock (hil run --realtime, hil bench, --dut process): the motion task's start
    jitter p99 must stay below this (cycle.jitter), ns; judged from the bus in process
    mode, plus observation.send_spread_ns (vehicle files held it as motion.jitter_bound_ns)"""
    observation: ObservationParams = Field(default_factory=ObservationParams)
    """how the bench sees a controller running as its own process (``--dut process``)"""
    stopping: StoppingParams = Field(default_factory=StoppingParams)
    """what the stopping-distance bounds (``stop.distance``) add to the vehicle file"""
    stimulus: StimulusParams = Field(default_factory=StimulusParams)
    """``--stimulus dac``: the DAC, the analog path, the stimulus correction
    (docs/hil-wiring.md)"""


def load_bench_params(path: str | Path | None) -> BenchParams:
    """The defaults, or a YAML file's overrides of them.

    Raises:
        ConfigError: unreadable file, unknown key or a value out of range (file:line).
    """
    if path is None:
        return BenchParams()
    return load_model(Path(path), BenchParams)


@dataclass
class DriveFrameTap:
    """Arrival times (s of run time) of each drive's heartbeats and speed feedback.

    Called with every frame the drive protocol sends or receives (``Rig(frame_tap=)``);
    only non-RTR frames with the ids the protocol names
    (``DriveProtocol.cyclic_frame_ids``: side -> (heartbeat id, feedback id)) are
    kept (only a drive sends those, so our own echoed frames never count). The ids
    may be given later with :meth:`watch` (the protocol is built with the tap).
    ``node_ids`` (side -> node id) name the drives in the checks' messages.
    """

    frame_ids: dict[str, tuple[int, int]] = field(default_factory=dict)
    node_ids: dict[str, int] = field(default_factory=dict)
    heartbeats: dict[str, list[float]] = field(default_factory=dict)
    encoders: dict[str, list[float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._by_id: dict[int, list[float]] = {}
        self.watch(self.frame_ids, self.node_ids)

    def watch(self, frame_ids: dict[str, tuple[int, int]], node_ids: dict[str, int]) -> None:
        """Keep the frames of these drives: side -> (heartbeat id, feedback id); their
        node ids, side -> id."""
        self.frame_ids, self.node_ids = dict(frame_ids), dict(node_ids)
        for side, (hb_id, fb_id) in self.frame_ids.items():
            self.heartbeats[side] = self._by_id[hb_id] = []
            self.encoders[side] = self._by_id[fb_id] = []

    def __call__(self, msg: can.Message) -> None:
        times = self._by_id.get(msg.arbitration_id)
        if times is not None and not msg.is_remote_frame and not msg.is_extended_id:
            times.append(msg.timestamp)


def make_check(name: str, ok: bool, detail: str, t_s: float | None = None,
               value: float | None = None, bound: float | None = None) -> CheckResult:
    """A :class:`CheckResult` from a boolean verdict (t_s in s; value/bound in their units)."""
    return CheckResult(name, "pass" if ok else "fail", detail, t_s, value, bound)


def _rolling(x: np.ndarray, w: int, fn: str) -> np.ndarray:
    """Trailing-window max/min over ``w`` rows (the first ``w - 1`` rows: NaN)."""
    out = np.full(x.shape, np.nan)
    if x.size >= w:
        out[w - 1:] = getattr(sliding_window_view(x, w), fn)(axis=1)
    return out


def wheel_columns(signals: Signals, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``t_s`` (s) and ``side``'s commanded and measured wheel speeds (rad/s), as floats."""
    def col(name: str) -> np.ndarray:
        return np.asarray(signals.columns[name], dtype=np.float64)
    return col("t_s"), col(f"wheel_{side}_cmd_radps"), col(f"wheel_{side}_meas_radps")


def steady_rows(signals: Signals, side: str, params: BenchParams, rate_hz: int) -> np.ndarray:
    """Rows where ``side``'s wheel command and the state held still for the settle time."""
    cmd = np.asarray(signals.columns[f"wheel_{side}_cmd_radps"], dtype=np.float64)
    st = np.asarray(signals.columns["state"])
    ok = np.isin(st, _STEADY_STATES) & (np.asarray(signals.columns["fault_latched"]) == 0)
    w = max(2, round(params.tracking_settle_s * rate_hz))
    span = _rolling(cmd, w, "max") - _rolling(cmd, w, "min")
    all_ok = _rolling(ok.astype(np.float64), w, "min")
    return (span <= params.tracking_tol_radps) & (all_ok == 1.0)


def check_tracking(signals: Signals, side: str, params: BenchParams,
                   rate_hz: int) -> tuple[CheckResult, dict[str, Any]]:
    """``bench.tracking.<side>`` (see the module docstring) and its figures."""
    name = f"bench.tracking.{side}"
    t, cmd, meas = wheel_columns(signals, side)
    idx = np.flatnonzero(steady_rows(signals, side, params, rate_hz))
    if idx.size == 0:
        return make_check(name, True, "no steady command to judge"), {"steady_rows": 0}
    err = np.abs(meas[idx] - cmd[idx])
    tol = params.tracking_tol_radps + params.tracking_tol_frac * np.abs(cmd[idx])
    out = ~(err <= tol)
    frac = float(np.count_nonzero(out)) / idx.size
    worst = int(np.argmax(err - tol))
    i = idx[worst]
    figures = {"steady_rows": int(idx.size), "out_fraction": frac,
               "max_err_radps": float(err.max()), "rms_err_radps": float(np.sqrt(np.mean(err**2)))}
    detail = (f"wheel {side}: {100 * (1 - frac):.1f} % of {idx.size} steady rows within "
              f"{params.tracking_tol_radps:g} rad/s + {100 * params.tracking_tol_frac:g} %; "
              f"worst |err| {err[worst]:.3g} rad/s at t = {t[i]:.3f} s")
    ok = frac <= params.tracking_max_out_fraction
    return make_check(name, ok, detail, float(t[i]), float(err[worst]), float(tol[worst])), figures


def _first_cross(x: np.ndarray, start: int, stop: int, level: float, up: bool) -> int | None:
    seg = x[start:stop]
    hit = np.flatnonzero(seg >= level if up else seg <= level)
    return start + int(hit[0]) if hit.size else None


def check_latency(signals: Signals, side: str, params: BenchParams,
                  rate_hz: int) -> tuple[CheckResult, dict[str, Any]]:
    """``bench.latency.<side>`` (see the module docstring) and the measured steps."""
    name = f"bench.latency.{side}"
    t, cmd, meas = wheel_columns(signals, side)
    steady = steady_rows(signals, side, params, rate_hz)
    edges = np.flatnonzero(np.diff(steady.astype(np.int8)))
    ends = [int(i) for i in edges if steady[i]]            # last row of a plateau
    starts = [int(i) + 1 for i in edges if not steady[i]]  # first row of a plateau
    w = max(2, round(params.tracking_settle_s * rate_hz))
    steps: list[dict[str, float]] = []
    for e in ends:
        nxt = [s for s in starts if s > e]
        if not nxt:
            break
        s = nxt[0]
        first = max(0, e - w + 1)             # the plateau's value: its last window's start
        a, b = float(cmd[first]), float(cmd[s])
        if abs(b - a) < params.step_min_radps:
            continue
        moved = np.flatnonzero(np.abs(cmd[first:s + 1] - a) > 1e-9)
        dep = first + int(moved[0]) - 1 if moved.size else e   # last row at the plateau
        up, level = b > a, a + 0.63 * (b - a)
        ic = _first_cross(cmd, dep, s + 1, level, up)
        im = _first_cross(meas, dep, s + 1, level, up)
        step = {"t_s": float(t[dep]), "from_radps": a, "to_radps": b,
                "lag_63_s": math.inf, "response_63_s": math.inf}
        if ic is not None and im is not None:
            step.update(lag_63_s=float(t[im] - t[ic]), response_63_s=float(t[im] - t[dep]))
        steps.append(step)
    if not steps:
        return make_check(name, True, "no command step to measure"), {"steps": []}
    worst = max(steps, key=lambda d: d["lag_63_s"])
    lag = worst["lag_63_s"]
    detail = (f"wheel {side}: {len(steps)} steps; worst lag to 63 % {lag * 1e3:.1f} ms "
              f"(step {worst['from_radps']:.3g} -> {worst['to_radps']:.3g} rad/s at "
              f"t = {worst['t_s']:.3f} s), bound {params.latency_max_s * 1e3:g} ms")
    return (make_check(name, lag <= params.latency_max_s, detail, worst["t_s"], lag,
                    params.latency_max_s), {"steps": steps})


def drive_link_figures(times: list[float], t_end_s: float, period_s: float) -> dict[str, Any]:
    """Count, rate (Hz), largest gap (s) and last arrival (s) of frames in [0, t_end_s]."""
    a = np.asarray(times, dtype=np.float64)
    a = a[(a >= 0.0) & (a <= t_end_s)]
    rate = (a.size - 1) / float(a[-1] - a[0]) if a.size >= 2 and a[-1] > a[0] else None
    return {"count": int(a.size), "rate_hz": rate, "nominal_hz": 1.0 / period_s,
            "max_gap_s": float(np.diff(a).max()) if a.size >= 2 else None,
            "first_s": float(a[0]) if a.size else None,
            "last_s": float(a[-1]) if a.size else None}


def check_link(tap: DriveFrameTap, vehicle: VehicleConfig, t_end_s: float,
               params: BenchParams) -> tuple[list[CheckResult], dict[str, Any]]:
    """Heartbeat and feedback rates and liveness per drive, over [0, t_end_s] (s)."""
    d = vehicle.drive
    out: list[CheckResult] = []
    figures: dict[str, Any] = {}
    for side in SIDES:
        who = f"drive {side} (node {tap.node_ids[side]})"
        hb = drive_link_figures(tap.heartbeats[side], t_end_s, d.heartbeat_period_s)
        enc = drive_link_figures(tap.encoders[side], t_end_s, d.feedback_interval_s)
        for what, fig in (("heartbeat", hb), ("feedback", enc)):
            nominal, rate = fig["nominal_hz"], fig["rate_hz"]
            lo, hi = (nominal * (1 - params.rate_tolerance_frac),
                      nominal * (1 + params.rate_tolerance_frac))
            ok = rate is not None and lo <= rate <= hi
            shown = "none" if rate is None else f"{rate:.1f} Hz"
            out.append(make_check(f"bench.{what}_rate.{side}", ok,
                               f"{who}: {what} {shown} from {fig['count']} frames "
                               f"(bounds {lo:.1f}..{hi:.1f} Hz)", None, rate, nominal))
        last_hb, last_enc = hb["last_s"], enc["last_s"]
        hb_ok = last_hb is not None and t_end_s - last_hb <= d.heartbeat_timeout_s
        enc_ok = last_enc is not None and t_end_s - last_enc <= d.feedback_timeout_s
        heard = [x for x in (last_hb, last_enc) if x is not None]
        silent_since = None if hb_ok and enc_ok else (max(heard) if heard else 0.0)
        if silent_since is None:
            detail = f"{who}: heard until the end ({t_end_s:.3f} s)"
        else:
            detail = (f"{who} went silent at t = {silent_since:.3f} s (last heartbeat "
                      f"{_s(last_hb)}, last encoder {_s(last_enc)}; run ended at "
                      f"{t_end_s:.3f} s)")
        out.append(make_check(f"bench.alive.{side}", silent_since is None, detail, silent_since))
        figures[side] = {"node_id": tap.node_ids[side], "heartbeat": hb, "encoder": enc,
                         "silent_since_s": silent_since}
    return out, figures


def _s(x: float | None) -> str:
    return "never" if x is None else f"{x:.3f} s"


def check_loop(stats: dict[str, TaskStats], latency: dict[str, LatencyStats],
               vehicle: VehicleConfig, params: BenchParams) -> list[CheckResult]:
    """``bench.loop.overruns`` and ``bench.loop.sample_to_frame``."""
    out: list[CheckResult] = []
    m = stats.get("motion")
    if m is None or m.calls == 0:
        out.append(make_check("bench.loop.overruns", True, "the motion loop did not run"))
    else:
        frac = m.overruns / m.calls
        out.append(make_check("bench.loop.overruns", frac <= params.max_overrun_fraction,
                           f"{m.overruns} of {m.calls} motion ticks overran ({m.missed} "
                           f"deadlines missed), bound {100 * params.max_overrun_fraction:g} %",
                           None, frac, params.max_overrun_fraction))
    bound_s = params.sample_to_frame_p99_s or vehicle.safety.stale_sample_s
    lat = latency.get("sample_to_frame")
    if lat is None or lat.count == 0:
        out.append(make_check("bench.loop.sample_to_frame", True, "no frame sent"))
    else:
        p99 = lat.p99_ns / NS_PER_S
        out.append(make_check("bench.loop.sample_to_frame", p99 <= bound_s,
                           f"ADC sample to frames sent: p50 {lat.p50_ns / 1e6:.2f} ms, p99 "
                           f"{p99 * 1e3:.2f} ms, max {lat.max_ns / 1e6:.2f} ms "
                           f"(bound p99 {bound_s * 1e3:g} ms)", None, p99, bound_s))
    return out


def check_error_frames(rx_error_frames: int) -> CheckResult:
    """``bench.error_frames``: no CAN error frame was received."""
    return make_check("bench.error_frames", rx_error_frames == 0,
                   f"{rx_error_frames} CAN error frames received", None,
                   float(rx_error_frames), 0.0)


def check_stop(confirm: dict[str, float | None], node_ids: dict[str, int],
               params: BenchParams) -> list[CheckResult]:
    """``bench.stop.<side>`` from the seconds each drive took to report IDLE (None: never)."""
    out = []
    for side in SIDES:
        after = confirm.get(side)
        who = f"drive {side} (node {node_ids[side]})"
        detail = (f"{who} reported IDLE {after * 1e3:.0f} ms after the final stop"
                  if after is not None else
                  f"{who} did not report IDLE within {params.stop_confirm_timeout_s:g} s "
                  "of the final stop")
        out.append(make_check(f"bench.stop.{side}", after is not None, detail, None, after,
                           params.stop_confirm_timeout_s))
    return out


def hardware_checks(signals: Signals, vehicle: VehicleConfig, params: BenchParams,
                    sched: Scheduler, tap: DriveFrameTap, confirm: dict[str, float | None],
                    rx_error_frames: int, run_s: float) -> tuple[list[CheckResult], dict[str, Any]]:
    """Every real-hardware check of a run that lasted ``run_s`` (s), and the figures of the
    report's ``bench`` section (``drives`` per side, ``loop`` timing)."""
    rate = vehicle.motion.rate_hz
    link_checks, drives = check_link(tap, vehicle, run_s, params)
    checks: list[CheckResult] = []
    for side in SIDES:
        tr, tr_fig = check_tracking(signals, side, params, rate)
        la, la_fig = check_latency(signals, side, params, rate)
        checks += [tr, la]
        drives[side].update(tracking=tr_fig, latency=la_fig, stop_idle_after_s=confirm[side])
    checks += link_checks
    checks += check_stop(confirm, tap.node_ids, params)
    checks.append(check_error_frames(rx_error_frames))
    stats, lat = sched.stats(), sched.latency_stats()
    checks += check_loop(stats, lat, vehicle, params)
    loop = {"tasks": {k: dataclasses.asdict(v) for k, v in stats.items()},
            "latency": {k: dataclasses.asdict(v) for k, v in lat.items()}}
    return checks, {"drives": drives, "loop": loop}


__all__ = [
    "SIDES",
    "BenchParams",
    "DriveFrameTap",
    "check_error_frames",
    "check_latency",
    "check_link",
    "check_loop",
    "check_stop",
    "check_tracking",
    "drive_link_figures",
    "hardware_checks",
    "load_bench_params",
    "make_check",
    "steady_rows",
]
