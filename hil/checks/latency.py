"""``latency.sample_to_command``: from a sample to the first motion command that reflects it.

Judged where time is real: process mode (``hil run --dut process``, ``hil bench --dut
process``: the commands as the bus shows them, the samples as the bench sent them) and
``hil bench`` (the rows it recorded, one per motion tick, against the scenario's
samples at their run times). In simulated time a sample's command comes at the next
motion tick by construction (tests/firmware_bridge/test_intent_trigger.py).

Which samples change the command, from the bench's own knowledge: the intent law
(:func:`firmware_bridge.intent.intent_tick`, or the vehicle's joystick) on each sample
the controller was given says where the rider's intent turns on or off
(:func:`intent_changes`). Two kinds are judged, with no thumb pressed:

* **start**: the intent turns on while the controller is READY with a zero command
  (the row at or before the sample): the first row at or after the sample with a
  non-zero v or ω reflects it;
* **stop**: the intent turns off while DRIVING, the command not already falling at
  the full deceleration (a release ramped through the dead zone has): the first row
  at or after the sample whose command falls by a full deceleration step
  (``a_max_mps2`` or ``alpha_max_radps2`` over one motion period; on a drive protocol
  of integer units, CiA 402's rpm, less the rounding of the two observed commands), or
  to zero, reflects it.

Latency = that row's time - the sample's time; the check passes when every judged
latency is at most the vehicle file's ``intent.sample_to_command_s``. A change after
which the controller faulted or left READY/DRIVING before a command came is not
judged (a fault explains it); one with no reflecting row before the run ended fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.intent import IntentParams, intent_tick, thumb_pressures
from firmware_bridge.joystick import input_device
from firmware_bridge.states import ControllerState as S
from hil.record.results import CheckResult
from hil.record.signals import Signals

NAME = "latency.sample_to_command"
#: a command step counts as a full deceleration step within this fraction (float32
#: commands on the bus, the limiter's last step to zero may be shorter: zero counts)
DECEL_TOLERANCE = 1e-3
_READY, _DRIVING = int(S.READY), int(S.DRIVING)
Kind = Literal["start", "stop"]


@dataclass(frozen=True)
class IntentChange:
    """A sample where the rider's intent turns on (``start``) or off (``stop``), s."""

    t_s: float
    kind: Kind


def intent_changes(t_s: np.ndarray, values: np.ndarray, vehicle: VehicleConfig,
                   profile: RiderProfile) -> list[IntentChange]:
    """The samples (times ``t_s``, s; ``values`` (T, n) ADC units, in time order) where
    the intent turns on or off with no thumb pressed (a non-finite sample is inactive)."""
    params = IntentParams.from_config(vehicle, profile)
    joystick = input_device(vehicle)
    threshold = vehicle.safety.thumb_press_threshold
    out: list[IntentChange] = []
    prev: bool | None = None
    for t, row in zip(np.asarray(t_s, dtype=np.float64), np.asarray(values, dtype=float),
                      strict=True):
        raw = row.tolist()
        if not all(math.isfinite(x) for x in raw):
            active, thumbs = False, (0.0, 0.0)
        elif joystick is None:
            active, thumbs = intent_tick(raw, params).active, thumb_pressures(raw, params)
        else:
            it, tl, tr = joystick.read(raw)
            active, thumbs = it.active, (tl, tr)
        if prev is not None and active != prev and max(thumbs) <= threshold:
            out.append(IntentChange(float(t), "start" if active else "stop"))
        prev = active
    return out


def _reflected(kind: Kind, v: np.ndarray, w: np.ndarray, i0: int, dv: float,
               dw: float) -> np.ndarray:
    """Rows from ``i0`` on whose command reflects a change of ``kind``; ``dv``/``dw``: the
    least fall (m/s, rad/s) between two rows that counts as a full deceleration step."""
    if kind == "start":
        return (v[i0:] != 0.0) | (w[i0:] != 0.0)
    pv, pw = np.abs(v[i0 - 1:-1]), np.abs(w[i0 - 1:-1])
    cv, cw = np.abs(v[i0:]), np.abs(w[i0:])
    falls = (((pv - cv >= dv) & (pv > cv)) | ((pw - cw >= dw) & (pw > cw))
             | ((cv == 0.0) & (cw == 0.0) & ((pv > 0.0) | (pw > 0.0))))
    return falls & (cv <= pv) & (cw <= pw)


def measure(signals: Signals, changes: list[IntentChange], vehicle: VehicleConfig,
            cmd_error: tuple[float, float] = (0.0, 0.0)) -> list[dict[str, Any]]:
    """Each change with its latency (``latency_s``; None: not judged, ``why``).
    ``cmd_error``: how far an observed command (v m/s, ω rad/s) may be from the
    controller's own (a drive protocol of integer units, CiA 402's rpm: half a unit at
    each wheel); a full deceleration step may then look that much shorter at each end."""
    c = signals.columns
    t = np.asarray(c["t_s"], dtype=np.float64)
    st = np.asarray(c["state"]).astype(np.int64)
    v = np.asarray(c["v_cmd_mps"], dtype=np.float64)
    w = np.asarray(c["omega_cmd_radps"], dtype=np.float64)
    latched = np.asarray(c["fault_latched"], dtype=np.float64)
    dt = 1.0 / vehicle.motion.rate_hz
    v_err, w_err = cmd_error
    dv = vehicle.limits.a_max_mps2 * dt * (1 - DECEL_TOLERANCE) - 2 * v_err
    dw = vehicle.limits.alpha_max_radps2 * dt * (1 - DECEL_TOLERANCE) - 2 * w_err
    out: list[dict[str, Any]] = []
    for ch in changes:
        rec: dict[str, Any] = {"t_s": ch.t_s, "kind": ch.kind, "latency_s": None}
        i0 = int(np.searchsorted(t, ch.t_s, side="left"))   # the first row at or after it
        before = i0 - 1
        if before < 1 or i0 >= t.size:
            rec["why"] = "outside the recorded ticks"
        elif ch.kind == "start" and not (st[before] == _READY and v[before] == 0.0
                                         and w[before] == 0.0):
            rec["why"] = "not READY at rest"
        elif ch.kind == "stop" and (st[before] != _DRIVING or _reflected(
                "stop", v, w, before, dv, dw)[0]):
            rec["why"] = "not DRIVING, or already decelerating"
        else:
            hit = np.flatnonzero(_reflected(ch.kind, v, w, i0, dv, dw))
            left = np.flatnonzero((latched[i0:] != 0.0)
                                  | ~np.isin(st[i0:], (_READY, _DRIVING)))
            if hit.size and (not left.size or hit[0] <= left[0]):
                rec["latency_s"] = float(t[i0 + hit[0]] - ch.t_s)
            elif left.size:
                rec["why"] = "the controller left READY/DRIVING first"
            else:
                rec["why"] = "no command reflected it before the run ended"
                rec["failed"] = True
        out.append(rec)
    return out


def check_sample_to_command(signals: Signals, changes: list[IntentChange],
                            vehicle: VehicleConfig, cmd_error: tuple[float, float] = (0.0, 0.0),
                            ) -> tuple[CheckResult, dict[str, Any]]:
    """``latency.sample_to_command`` (module docstring) against ``vehicle``'s
    ``intent.sample_to_command_s``, and its figures (each change, p50/p99/max, s);
    ``cmd_error`` as :func:`measure`'s."""
    bound = vehicle.intent.sample_to_command_s
    recs = measure(signals, changes, vehicle, cmd_error)
    lat = np.array([r["latency_s"] for r in recs if r["latency_s"] is not None])
    missing = [r for r in recs if r.get("failed")]
    figures: dict[str, Any] = {"bound_s": bound, "changes": recs, "judged": int(lat.size)}
    if lat.size:
        figures.update(p50_s=float(np.percentile(lat, 50)), p99_s=float(np.percentile(lat, 99)),
                       max_s=float(lat.max()))
    if missing:
        m = missing[0]
        return (CheckResult(NAME, "fail", f"the {m['kind']} at t = {m['t_s']:.4f} s: "
                            f"{m['why']} (bound {bound * 1e3:g} ms)", m["t_s"], None, bound),
                figures)
    if not lat.size:
        return (CheckResult(NAME, "pass", f"no intent change to measure ({len(recs)} seen, "
                            "none from READY at rest or DRIVING)", None, None, bound), figures)
    worst = max((r for r in recs if r["latency_s"] is not None), key=lambda r: r["latency_s"])
    ok = worst["latency_s"] <= bound
    detail = (f"{lat.size} intent changes (of {len(recs)}): sample to first command p50 "
              f"{figures['p50_s'] * 1e3:.2f} ms, max {worst['latency_s'] * 1e3:.2f} ms (the "
              f"{worst['kind']} at t = {worst['t_s']:.4f} s) {'<=' if ok else '>'} "
              f"{bound * 1e3:g} ms (intent.sample_to_command_s)")
    return (CheckResult(NAME, "pass" if ok else "fail", detail, worst["t_s"],
                        worst["latency_s"], bound), figures)


__all__ = ["NAME", "IntentChange", "check_sample_to_command", "intent_changes", "measure"]
