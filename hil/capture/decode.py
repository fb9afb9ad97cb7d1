"""Checking a captured CAN log: rebuild what signals it can, then run the checks.

A capture (BLF, ASC, candump ``-L`` ``.log``, or any format ``can.LogReader``
reads) is decoded with the repository's DBC for the vehicle's drive node ids
(:func:`firmware_bridge.can.odrive.dbc.dbc_for_nodes` for the vehicle's firmware
generation, cantools). From the drives'
frames it rebuilds, one row per motion tick:

- ``t_s``: seconds of run time: 0 is the controller's first status frame (sent with
  its first motion tick in every mode, so a run's own capture has the run's times),
  or the capture's first frame when it has none;
- ``wheel_{left,right}_cmd_radps``: Set_Input_Vel (motor turns/s → wheel rad/s
  with the vehicle's gear ratio and wheel signs), held between frames;
- ``v_cmd_mps``, ``omega_cmd_radps``: the body command of those wheel commands;
- ``cmd_frames_{left,right}``: Set_Input_Vel frames to that drive in the tick;
- ``wheel_{left,right}_meas_radps``: the last Get_Encoder_Estimates velocity;
- ``drive_{left,right}_axis_state``, ``drive_{left,right}_axis_error``: the last
  heartbeat;
- ``x_m``, ``y_m``, ``heading_rad``: the measured wheel speeds integrated
  (:class:`hil.sim.plant.Plant`).

Ticks are the controller's command batches: a Set_Input_Vel frame opens a new
tick when more than half a motion period (plus the capture's time tolerance, for
frames timed on the wire) has passed since the current tick opened, or when it is a
later second frame to the same drive (on the wire, a late tick and the next one on
time can arrive closer than half a period; the controller sends one command per
drive per tick). Two frames to one drive at the same instant count 2 in one tick,
which ``cycle.frames`` fails. A gap of missing ticks becomes rows with zero
frames, at the motion period (not with a time tolerance: on the wire a stalled
sender's ticks come late, which a wall-clock run judges as lateness, ``cycle.jitter``). Rows start at the first tick at or after run time 0
holding a command to both drives and end at the capture's last frame (or at the
``until_s`` given).

The controller's status frames (state, fault cause, backward gate, intent, COP,
pressure) are decoded by :mod:`hil.capture.status_frames` when its DBC exists; they add
their columns, and with them the checks that need them. Every always-on check
whose signals are missing is reported ``not_run`` with the signal it needs
(:data:`hil.checks.always_on.CHECK_SIGNALS`).

Bad input raises :class:`~firmware_bridge.errors.ConfigError` before anything
is written: a capture python-can cannot read, no frame of the vehicle's drives,
no Set_Input_Vel, a DBC mismatch (most frames of a DBC id with another length).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from cantools.database.can import Database

from firmware_bridge.can.odrive.config import OdriveDriveConfig
from firmware_bridge.can.odrive.dbc import dbc_for_nodes, message_name
from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.capture.frames import Frames, read_capture
from hil.capture.status_frames import StatusDecoder
from hil.record.signals import Event, EventKind, Signals
from hil.sim.plant import Plant

NS_PER_S = 1_000_000_000
SIDES = ("left", "right")
#: an id whose frames have another length than its DBC message this often (fraction of
#: its frames, or more) is a DBC mismatch; fewer are counted as damaged frames and ignored
MISMATCH_FRACTION = 0.5
#: slack on the row window's ends (s): float rounding of frame times
_EPS_S = 1e-9


@dataclass
class DecodedCapture:
    """What a capture held: the rebuilt table, events, and frame counts."""

    signals: Signals
    counts: dict[str, int] = field(default_factory=dict)
    status: bool = False
    #: where run time 0 lies in the capture (s after its first frame)
    origin_s: float = 0.0


def check_lengths(path: Path, frames: Frames, db: Database) -> int:
    """Refuse a DBC mismatch; returns how many damaged (wrong-length) frames to ignore.

    Raises:
        ConfigError: an id of the DBC whose frames mostly have another length.
    """
    damaged = 0
    for msg in db.messages:
        sel = (frames.ids == msg.frame_id) & ~frames.remote
        n = int(sel.sum())
        if n == 0:
            continue
        bad = sel & (frames.dlc != msg.length)
        nb = int(bad.sum())
        if nb and nb >= MISMATCH_FRACTION * n:
            i = int(np.flatnonzero(bad)[0])
            raise ConfigError(str(path), f"frame 0x{msg.frame_id:03X}",
                              f"{msg.name} is {msg.length} bytes in the DBC, but {nb} of its "
                              f"{n} frames have another length (first: {frames.dlc[i]} bytes "
                              f"at t = {frames.t_s[i]:.6f} s): DBC mismatch")
        damaged += nb
    return damaged


def _decode(db: Database, frames: Frames, sel: np.ndarray, signal: str) -> np.ndarray:
    """One signal of the selected frames (all of one DBC message), as float64; each
    distinct payload is decoded once (a steady command repeats its bytes)."""
    out = np.empty(int(sel.sum()), dtype=np.float64)
    seen: dict[tuple[int, bytes], float] = {}
    for k, i in enumerate(np.flatnonzero(sel)):
        key = (int(frames.ids[i]), frames.data[i])
        x = seen.get(key)
        if x is None:
            vals = db.decode_message(key[0], key[1], decode_choices=False)
            x = seen[key] = float(vals[signal])  # type: ignore[call-overload,index,arg-type]
        out[k] = x
    return out


def _ticks(t: np.ndarray, side: np.ndarray, period_s: float,
           tolerance_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Group Set_Input_Vel frames (times in capture order, ``side`` 0/1 of each) into
    ticks; (tick start times, tick of each frame). See the module docstring for the rule."""
    starts: list[float] = []
    tick_of = np.empty(len(t), dtype=np.int64)
    t_open = -math.inf
    gap = period_s / 2 + tolerance_s
    in_tick = [False, False]
    for k in range(len(t)):
        tk, sk = float(t[k]), int(side[k])
        if tk - t_open > gap or (in_tick[sk] and tk > t_open):
            starts.append(tk)
            t_open = tk
            in_tick = [False, False]
        in_tick[sk] = True
        tick_of[k] = len(starts) - 1
    return np.asarray(starts), tick_of


def _grid(starts: np.ndarray, t_end: float, period_s: float, *,
          fill_gaps: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Row times: every tick start, missed ticks filled in at the period (``fill_gaps``),
    and rows on to ``t_end``; (row times, row index of each tick)."""
    rows: list[float] = []
    row_of = np.empty(len(starts), dtype=np.int64)
    for k, ts in enumerate(starts):
        if rows and fill_gaps:
            last = rows[-1]
            gap = round((ts - last) / period_s) - 1
            rows.extend([last + period_s * (j + 1) for j in range(max(gap, 0))])
        row_of[k] = len(rows)
        rows.append(float(ts))
    last = rows[-1]
    extra = math.floor((t_end - last) / period_s + 1e-9)
    rows.extend([last + period_s * (j + 1) for j in range(extra)])
    return np.asarray(rows), row_of


def _hold(row_t: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The last value at or before each row time (NaN before the first)."""
    k = np.searchsorted(t, row_t + 1e-9, side="right") - 1
    out = np.where(k >= 0, x[np.maximum(k, 0)], np.nan)
    return out.astype(np.float64)


def _integrate(vehicle: VehicleConfig, t: np.ndarray, wl: np.ndarray,
               wr: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, y (m) and heading (rad) from measured wheel speeds (rad/s; NaN counts as 0)."""
    plant = Plant(vehicle.geometry, start_t_ns=round(t[0] * NS_PER_S) if len(t) else 0)
    xs, ys, hs = np.empty(len(t)), np.empty(len(t)), np.empty(len(t))
    l0, r0 = np.nan_to_num(wl), np.nan_to_num(wr)
    for i in range(len(t)):
        left, right = (float(l0[i - 1]), float(r0[i - 1])) if i else (0.0, 0.0)
        xs[i], ys[i], hs[i] = plant.advance_xyh(round(t[i] * NS_PER_S), left, right)
    return xs, ys, hs


def decode_capture(path: str | Path, vehicle: VehicleConfig, *,
                   status: StatusDecoder | None = None, time_tolerance_s: float = 0.0,
                   until_s: float | None = None, wall_clock: bool = False) -> DecodedCapture:
    """Read and decode a capture into a signal table (see the module docstring).

    ``status``: the decoder of the controller's status frames, or None (none decoded);
    ``time_tolerance_s``: how far apart (s) one tick's frames may reach the capture
    beyond half a motion period (0: the controller's own tick times, as an in-process
    run logs them; a capture taken on the wire: the delivery tolerance its run allowed);
    ``until_s``: rows at or after this run time are left out (a run's own capture: its
    duration, as a run's last tick is the one before it, so the stop after the end is
    not judged), None: to the last frame; ``wall_clock``: the controller's tick times
    come from a wall-clock loop (``hil bench``), so a tick it skipped (it ran late) is
    the lateness ``cycle.jitter`` judges, not a tick without frames: no row is filled in
    for it (as for a capture timed on the wire).

    Raises:
        ConfigError: bad input (see the module docstring); nothing is written.
    """
    p = Path(path)
    drive = vehicle.drive
    why = capture_unsupported(vehicle)
    if why is not None or not isinstance(drive, OdriveDriveConfig):
        raise ConfigError(vehicle.name, "drive.protocol", str(why))
    frames = read_capture(p)
    origin_s = _origin(frames, status)
    frames.t_s = frames.t_s - origin_s
    nodes = {"left": drive.node_ids.left, "right": drive.node_ids.right}
    db = dbc_for_nodes([nodes["left"], nodes["right"]], drive.firmware)
    drive_ids = {m.frame_id for m in db.messages}
    in_db = np.isin(frames.ids, list(drive_ids))
    if not in_db.any():
        raise ConfigError(str(p), "CAPTURE", "no frame of the vehicle's drives (node ids "
                          f"{nodes['left']}, {nodes['right']} of {vehicle.name}) in the capture")
    damaged = check_lengths(p, frames, db)
    if status is not None:
        damaged += check_lengths(p, frames, status.db)
    ok = ~frames.remote

    def select(side: str, command: str) -> np.ndarray:
        msg = db.get_message_by_name(message_name(nodes[side], command))
        return ok & (frames.ids == msg.frame_id) & (frames.dlc == msg.length)

    geo, signs = vehicle.geometry, vehicle.drive.wheel_signs
    k_wheel = {s: 2.0 * math.pi / (geo.gear_ratio * getattr(signs, s)) for s in SIDES}
    cmd_i, cmd_side, cmd_val = [], [], []
    for j, s in enumerate(SIDES):
        sel = select(s, "Set_Input_Vel")
        cmd_i.append(np.flatnonzero(sel))
        cmd_side.append(np.full(int(sel.sum()), j))
        cmd_val.append(_decode(db, frames, sel, "Input_Vel") * k_wheel[s])
    ci, cs, cv = (np.concatenate(x) for x in (cmd_i, cmd_side, cmd_val))
    order = np.argsort(ci, kind="stable")  # capture order
    ci, cs, cv = ci[order], cs[order], cv[order]
    ct = frames.t_s[ci]
    if not ((cs == 0).any() and (cs == 1).any()):
        raise ConfigError(str(p), "CAPTURE", "no Set_Input_Vel frame to "
                          f"{'both drives' if not cs.size else 'one of the drives'}: "
                          "no command to check")
    period_s = 1.0 / vehicle.motion.rate_hz
    starts, tick_of = _ticks(ct, cs, period_s, time_tolerance_s)
    t_end = float(frames.t_s[-1]) if until_s is None else min(float(frames.t_s[-1]), until_s)
    # timed on the wire, a late tick is the lateness cycle.jitter judges (as in every
    # wall-clock run), not a missing one: rows only where the controller sent
    row_t, row_of = _grid(starts, t_end, period_s,
                          fill_gaps=time_tolerance_s == 0.0 and not wall_clock)
    frame_row = row_of[tick_of]
    cols: dict[str, np.ndarray] = {"t_s": row_t}
    for j, s in enumerate(SIDES):
        sel = cs == j
        cols[f"wheel_{s}_cmd_radps"] = _hold(row_t, ct[sel], cv[sel])
        cols[f"cmd_frames_{s}"] = np.bincount(frame_row[sel], minlength=len(row_t)).astype(
            np.float64)
    in_window = (row_t <= t_end + _EPS_S) if until_s is None else (row_t < until_s - _EPS_S)
    keep = (~np.isnan(cols["wheel_left_cmd_radps"]) & ~np.isnan(cols["wheel_right_cmd_radps"])
            & (row_t >= -_EPS_S) & in_window)
    if not keep.any():
        raise ConfigError(str(p), "CAPTURE", "no tick with a command to both drives "
                          f"in [0, {t_end:g}] s of run time: no command to check")
    sel_rows = np.flatnonzero(keep)
    cols = {k: v[int(sel_rows[0]):int(sel_rows[-1]) + 1] for k, v in cols.items()}
    row_t = cols["t_s"]
    wl, wr = cols["wheel_left_cmd_radps"], cols["wheel_right_cmd_radps"]
    cols["v_cmd_mps"] = geo.wheel_radius_m * (wl + wr) / 2.0
    cols["omega_cmd_radps"] = geo.wheel_radius_m * (wr - wl) / geo.track_m
    counts: dict[str, int] = {"frames": len(frames), "drive_frames": int(in_db.sum()),
                              "set_input_vel": int(ct.size), "damaged_frames": damaged,
                              "error_frames": frames.error_frames, "rows": len(row_t)}
    for s in SIDES:  # a signal with no frame in the capture is left out, not made up
        sel = select(s, "Get_Encoder_Estimates")
        counts[f"encoder_{s}"] = int(sel.sum())
        if sel.any():
            vel = _decode(db, frames, sel, "Vel_Estimate") * k_wheel[s]
            cols[f"wheel_{s}_meas_radps"] = _hold(row_t, frames.t_s[sel], vel)
        sel = select(s, "Heartbeat")
        counts[f"heartbeat_{s}"] = int(sel.sum())
        for sig, col in (("Axis_State", "axis_state"), ("Axis_Error", "axis_error")):
            if sel.any():
                cols[f"drive_{s}_{col}"] = _hold(row_t, frames.t_s[sel],
                                                 _decode(db, frames, sel, sig))
    if "wheel_left_meas_radps" in cols and "wheel_right_meas_radps" in cols:
        cols["x_m"], cols["y_m"], cols["heading_rad"] = _integrate(
            vehicle, row_t, cols["wheel_left_meas_radps"], cols["wheel_right_meas_radps"])
    events = _drive_events(cols)
    got_status = False
    if status is not None:
        status_cols, status_events, n_status = status.decode(frames, row_t)
        counts["status_frames"] = n_status
        if n_status:
            cols.update(status_cols)
            events.extend(status_events)
            got_status = True
    return DecodedCapture(Signals(columns=cols, adc_channels=(), events=events), counts,
                          got_status, origin_s)


def capture_unsupported(vehicle: VehicleConfig) -> str | None:
    """Why a capture of ``vehicle``'s bus cannot be decoded (its drive protocol), or None."""
    if isinstance(vehicle.drive, OdriveDriveConfig):
        return None
    return (f"check-log decodes the ODrive CAN Simple protocol only (got "
            f"{vehicle.drive.protocol})")


def _origin(frames: Frames, status: StatusDecoder | None) -> float:
    """Run time 0 in the capture's time (s): the controller's first status frame, sent
    with its first motion tick in every mode (in process, the program, the bench, the
    vehicle), so frames before it (the drives' heartbeats while the program started, the
    bench's drive start-up) get negative times; without status frames, the first frame."""
    if status is None:
        return 0.0
    sel = np.isin(frames.ids, list(status.frame_ids)) & ~frames.remote
    return float(frames.t_s[int(np.argmax(sel))]) if sel.any() else 0.0


def _drive_events(cols: dict[str, np.ndarray]) -> list[Event]:
    """A drive-state event at each change of a drive's heartbeat state or error."""
    out: list[Event] = []
    t = cols["t_s"]
    for s in SIDES:
        if f"drive_{s}_axis_state" not in cols:
            continue
        st, er = cols[f"drive_{s}_axis_state"], cols[f"drive_{s}_axis_error"]
        key = np.where(np.isnan(st), -1, st) * 2**33 + np.where(np.isnan(er), -1, er)
        for i in np.flatnonzero(np.concatenate(([True], key[1:] != key[:-1]))):
            if np.isnan(st[i]):
                continue
            out.append(Event(float(t[i]), EventKind.STATE, "ERROR" if er[i] else "INFO", f"drive {s}: axis state "
                             f"{int(st[i])}, error 0x{int(er[i]):X}"))
    return out


def _num(x: float) -> str:
    """9 significant digits; whole numbers without a decimal point; ``nan`` for unknown."""
    if not math.isfinite(x):
        return str(x)
    return f"{int(x)}" if x.is_integer() and abs(x) < 2**53 else f"{x:.9g}"


def write_signals_csv(signals: Signals, path: str | Path, order: Sequence[str]) -> None:
    """``signals.csv`` of the rebuilt columns, in ``order`` (the ones present), 9 digits."""
    names = [n for n in order if n in signals.columns]
    names += sorted(n for n in signals.columns if n not in names)
    state_lut: dict[int, str] = {}
    if "state" in signals.columns:
        from firmware_bridge.states import ControllerState
        state_lut = {int(s): s.name for s in ControllerState}
    arrays: list[Any] = []
    for n in names:
        col = signals.columns[n]
        if n == "state":
            arrays.append(["" if np.isnan(c) else state_lut.get(int(c), str(int(c))) for c in col])
        else:
            arrays.append([_num(float(c)) for c in col])
    with Path(path).open("w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(names) + "\n")
        fh.writelines(",".join(row) + "\n" for row in zip(*arrays, strict=True))


__all__ = ["DecodedCapture", "capture_unsupported", "decode_capture", "write_signals_csv"]
