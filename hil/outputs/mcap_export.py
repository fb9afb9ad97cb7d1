"""A bench run in the flight recorder's schemas (``hil export RUN --mcap``).

The run's ``signals.csv`` (one row per motion tick) and CAN log become the same
topics a vehicle's flight recording has (:mod:`firmware_bridge.recorder.schemas`), so
a field recording and a bench run open side by side in Foxglove. Times are run time
(the file's origin is Unix time 0; a simulated run has no wall-clock date). What
the table does not hold is rebuilt from it: an intent tick at each intent deadline
(its values from the first row at or after it), an ``/qolo/adc`` sample whenever the
channels change (stamped with that tick), ``/odom`` from the plant's pose, and a
``/qolo/transition`` at each change of the state column (its reason is not in the
table). Values are those of ``signals.csv`` (9 significant digits): an export is for
viewing and for ``hil scenario-from-log``, not a byte-exact replay (the vehicle's own
recorder is that).
"""

from __future__ import annotations

import math
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np

from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.recorder import schemas as sc
from firmware_bridge.recorder.files import SessionInfo
from firmware_bridge.recorder.mcapfile import McapFile
from firmware_bridge.states import ControllerState
from hil.record.signals import Signals

NS_PER_S = 1_000_000_000


def _frames(can_log: Path | None) -> list[can.Message]:
    if can_log is None or not can_log.is_file():
        return []
    with can.LogReader(str(can_log)) as reader:
        return list(reader)


def export_run_mcap(signals: Signals, vehicle: VehicleConfig, vehicle_text: str,
                    profile: RiderProfile, profile_text: str, out: Path, *,
                    can_log: Path | None = None, source: str = "") -> int:
    """Write ``out`` (MCAP) from a run's table and CAN log; returns the messages written.

    Raises:
        OSError: ``out`` cannot be written.
    """
    info = SessionInfo(session_id=uuid.uuid4().hex, origin_unix_ns=0,
                       vehicle_name=vehicle.name, vehicle_text=vehicle_text,
                       profile_text=profile_text, rider=profile.rider,
                       channels=tuple(vehicle.channels), motion_rate_hz=vehicle.motion.rate_hz,
                       intent_rate_hz=vehicle.intent.rate_hz, program="hil export",
                       extra={"source": source})
    f = McapFile(out, info, 0, chunk_bytes=vehicle.recorder.chunk_bytes, fsync=False)
    try:
        n = _write(f, signals, vehicle, _frames(can_log))
    except BaseException:
        f.abandon()
        raise
    f.close()
    return n


def _col(signals: Signals, name: str, default: float = 0.0) -> np.ndarray:
    cols = signals.columns
    return np.asarray(cols[name], dtype=float) if name in cols else np.full(
        len(cols["t_s"]), default)


def _write(f: McapFile, s: Signals, vehicle: VehicleConfig, frames: list[can.Message]) -> int:
    t_ns = np.round(_col(s, "t_s") * NS_PER_S).astype(np.int64).tolist()
    c: dict[str, list[Any]] = {k: _col(s, k).tolist() for k in (
        "state", "cop", "pressure", "v_ref_mps", "omega_ref_radps", "v_cmd_mps",
        "omega_cmd_radps", "wheel_left_cmd_radps", "wheel_right_cmd_radps",
        "wheel_left_meas_radps", "wheel_right_meas_radps", "thumb_left", "thumb_right",
        "backward_gate", "x_m", "y_m", "heading_rad", "intent_active", "cmd_frames_left",
        "cmd_frames_right")}
    adc = np.column_stack([_col(s, f"adc_{ch}") for ch in vehicle.channels]).tolist()
    p_neutral = vehicle.intent.p_neutral
    r = vehicle.geometry.wheel_radius_m
    track = vehicle.geometry.track_m
    ir = vehicle.intent.rate_hz
    seq = fi = k_int = 0
    last_adc: list[float] | None = None
    prev_state: int | None = None
    odo_every = NS_PER_S // vehicle.recorder.odometry_rate_hz
    odo_next = 0
    for i, t in enumerate(t_ns):
        while fi < len(frames) and round(frames[fi].timestamp * NS_PER_S) <= t:
            m = frames[fi]
            fi += 1
            ft = round(m.timestamp * NS_PER_S)
            seq += 1
            f.write("/can/rx" if m.is_rx else "/can/tx", ft, sc.encode_frame(
                ft, m.arbitration_id, m.is_remote_frame, m.is_extended_id, m.is_error_frame,
                bytes(m.data)), seq)
        while k_int * NS_PER_S // ir <= t:  # every intent deadline up to this row
            ti = k_int * NS_PER_S // ir
            k_int += 1
            seq += 1
            if adc[i] != last_adc:
                last_adc = adc[i]
                f.write("/qolo/adc", ti, sc.encode_adc(ti, tuple(adc[i])), seq)
            pr = c["pressure"][i]
            f.write("/qolo/intent", ti, sc.encode_intent(
                ti, pr, c["cop"][i], c["v_ref_mps"][i], c["omega_ref_radps"][i],
                c["thumb_left"][i], c["thumb_right"][i], bool(c["intent_active"][i]),
                bool(pr < p_neutral), bool(c["backward_gate"][i]), True), seq)
        state = int(c["state"][i])
        seq += 1
        if prev_state is not None and state != prev_state:
            src, dst = ControllerState(prev_state).name, ControllerState(state).name
            f.write("/qolo/transition", t, sc.encode_transition(
                t, src, dst, "state column change (hil export)", "", 0, "", ""), seq)
        prev_state = state
        v, w = c["v_cmd_mps"][i], c["omega_cmd_radps"][i]
        wl, wr = c["wheel_left_meas_radps"][i], c["wheel_right_meas_radps"][i]
        f.write("/qolo/motion", t, sc.encode_motion(
            t, state, v, w, c["wheel_left_cmd_radps"][i], c["wheel_right_cmd_radps"][i],
            wl, wr, int(c["cmd_frames_left"][i]), int(c["cmd_frames_right"][i])), seq)
        f.write("/cmd_vel", t, sc.encode_twist(v, w), seq)
        if t >= odo_next:
            odo_next = t + odo_every
            vm, wm = 0.5 * r * (wl + wr), r * (wr - wl) / track
            h = c["heading_rad"][i]
            f.write("/odom", t, sc.encode_odometry(
                t, c["x_m"][i], c["y_m"][i], h if math.isfinite(h) else 0.0, vm, wm), seq)
    return f.messages


__all__ = ["export_run_mcap"]
