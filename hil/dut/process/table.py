"""Process mode's signal table: the observed ticks as the run's columns.

The bus shows the commands, the drives' feedback and the controller's status frame
(:mod:`hil.dut.bus_observer`); the ADC values and thumb pressures are the bench's
own (the samples it injected last before each tick), the pose is the plant
integrating the wheel speeds: the bench's simulated drives' own (as in-process: a drive
that goes silent still has a wheel), else, with external drives, the measured ones from
their feedback frames. docs/observing.md lists which is which.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, NamedTuple

import can
import numpy as np

from firmware_bridge.config import VehicleConfig
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.states import ControllerState
from hil.dut.bus_observer import BusObserver, Observation
from hil.record.signals import BASE_COLUMNS, Event, EventKind, Signals
from hil.sim.plant import Plant

NS_PER_S = 1_000_000_000
#: columns the bus cannot show (the reference before limiting): NaN in signals.csv,
#: left out of the checks (``gate.v_ref`` is ``not_run``)
NOT_OBSERVABLE = ("v_ref_mps", "omega_ref_radps")


class ObservedTable(NamedTuple):
    """A finished run's observation: the tables and each row's command spread."""

    judged: Signals      # the signals the checks judge (no unobservable columns)
    full: Signals        # the full table for signals.csv and the trace
    #: per row, s from the tick's first velocity command frame to its last (0: one or none)
    send_spread_s: np.ndarray


def tick_gap_s(v: VehicleConfig, delivery_tolerance_s: float) -> float:
    """How far apart (s) a tick's two commands may reach the bus: half a motion period
    plus the delivery tolerance (the controller sends them back to back)."""
    return 0.5 / v.motion.rate_hz + delivery_tolerance_s


def observed_signals(v: VehicleConfig, frames: Sequence[can.Message], *, t0_real: float | None,
                     duration_s: float, delivery_tolerance_s: float, stim: Any,
                     sent_t_s: list[float], sent_idx: list[int],
                     bench_events: Sequence[tuple[float, str]],
                     true_wheels: Sequence[tuple[float, float, float]] | None = None,
                     ) -> ObservedTable:
    """The tables of a finished run (:class:`ObservedTable`):
    its ``frames`` (receive times, s of the wall clock whose scenario start is
    ``t0_real``) through the :class:`~hil.dut.bus_observer.BusObserver`, one row per
    observed tick of scenario time up to ``duration_s``, with the bench's own events
    (``bench_events``: scenario time s, text). ``sent_t_s``/``sent_idx``: when each
    stimulus row was sent to the program. ``true_wheels``: the simulated drives' wheel
    speeds (scenario time s, rad/s left, right) the pose integrates; None: the measured
    ones (external drives)."""
    obs = BusObserver(v, tick_gap_s(v, delivery_tolerance_s), split_on_repeat=True,
                      status_rows=True)
    t0 = t0_real if t0_real is not None else 0.0
    for m in frames:
        obs.on_frame(m)
    ticks = [o for o in obs.finish() if 0.0 <= o.t_s - t0 <= duration_s]
    cols = observed_columns(v, ticks, t0, stim, sent_t_s, sent_idx, true_wheels)
    events = state_events(ticks, cols["t_s"])
    events += [Event(t, EventKind.BENCH, "WARN", text) for t, text in bench_events]
    events.sort(key=lambda e: e.t_s)
    full = Signals(columns=cols, adc_channels=tuple(v.channels), events=events)
    judged = {k: x for k, x in cols.items() if k not in NOT_OBSERVABLE}
    spread = np.array([o.spread_s for o in ticks], dtype=np.float64)
    return ObservedTable(Signals(columns=judged, adc_channels=tuple(v.channels), events=events),
                         full, spread)


def observed_columns(v: VehicleConfig, ticks: list[Observation], t0: float, stim: Any,
                     sent_t_s: list[float], sent_idx: list[int],
                     true_wheels: Sequence[tuple[float, float, float]] | None = None,
                     ) -> dict[str, np.ndarray]:
    """The run's columns, one row per observed tick (``t0``: the wall-clock second of
    scenario time 0); the pose from ``true_wheels`` (the wheel speeds last recorded at
    or before each tick) when given, else from the measured wheel speeds."""
    n = len(ticks)
    t = np.array([o.t_s - t0 for o in ticks], dtype=np.float64)
    cols: dict[str, np.ndarray] = {c: np.zeros(n) for c in BASE_COLUMNS}
    cols["t_s"] = t
    for name in NOT_OBSERVABLE:
        cols[name] = np.full(n, np.nan)
    for k, o in enumerate(ticks):
        st = o.status
        cols["v_cmd_mps"][k] = o.v_cmd_mps
        cols["omega_cmd_radps"][k] = o.omega_cmd_radps
        cols["wheel_left_cmd_radps"][k] = o.left_radps
        cols["wheel_right_cmd_radps"][k] = o.right_radps
        cols["wheel_left_meas_radps"][k] = o.left_meas_radps
        cols["wheel_right_meas_radps"][k] = o.right_meas_radps
        cols["cmd_frames_left"][k] = o.frames_left
        cols["cmd_frames_right"][k] = o.frames_right
        if st is None:
            cols["state"][k] = int(ControllerState.BOOT)
            continue
        cols["state"][k] = st.state
        cols["fault_latched"][k] = float(st.fault_cause != int(FaultKind.NONE))
        cols["backward_gate"][k] = float(st.backward_gate)
        cols["intent_active"][k] = float(st.intent_active)
        cols["cop"][k] = st.cop
        cols["pressure"][k] = st.pressure
    wl, wr = pose_wheels(cols, true_wheels)
    plant = Plant(v.geometry)
    for k in range(n):
        x, y, h = plant.advance_xyh(round(t[k] * NS_PER_S), wl[k], wr[k])
        cols["x_m"][k], cols["y_m"][k], cols["heading_rad"][k] = x, y, h
    # the bench's own: the values injected last before each tick
    sent_t = np.asarray(sent_t_s, dtype=np.float64)
    pick = np.searchsorted(sent_t, t, side="right") - 1
    idx = np.asarray(sent_idx, dtype=np.int64)
    vals = np.asarray(stim.values, dtype=np.float64)
    for j, ch in enumerate(v.channels):
        col = np.zeros(n)
        ok = pick >= 0
        if idx.size:
            col[ok] = vals[idx[pick[ok]], j]
        cols[f"adc_{ch}"] = col
    thumbs = v.sensors.thumbs
    chans = list(v.channels)
    for side, ch in (("left", thumbs.left), ("right", thumbs.right)):
        if ch in chans:
            cols[f"thumb_{side}"] = cols[f"adc_{ch}"].copy()
    return cols


def pose_wheels(cols: dict[str, np.ndarray],
                true_wheels: Sequence[tuple[float, float, float]] | None,
                ) -> tuple[np.ndarray, np.ndarray]:
    """The wheel speeds (rad/s, left and right, one per row of ``cols``) the pose
    integrates: of ``true_wheels`` the last at or before each row's ``t_s`` (zero before
    the first), else the measured ones."""
    if true_wheels is None:
        return cols["wheel_left_meas_radps"], cols["wheel_right_meas_radps"]
    tw = np.asarray(true_wheels, dtype=np.float64).reshape(-1, 3)
    pick = np.searchsorted(tw[:, 0], cols["t_s"], side="right") - 1
    ok = pick >= 0
    wl, wr = np.zeros(pick.size), np.zeros(pick.size)
    wl[ok], wr[ok] = tw[pick[ok], 1], tw[pick[ok], 2]
    return wl, wr


def state_events(ticks: list[Observation], t: np.ndarray) -> list[Event]:
    """A state event at each observed state change; FAULT/ESTOP with the cause's kind."""
    out: list[Event] = []
    prev: tuple[int, int] | None = None
    for k, o in enumerate(ticks):
        if o.status is None:
            continue
        cur = (o.status.state, o.status.fault_cause)
        if prev is not None and cur[0] != prev[0]:
            src, dst = ControllerState(prev[0]), ControllerState(cur[0])
            fault = None
            if dst in (ControllerState.FAULT, ControllerState.ESTOP) and cur[1]:
                fault = FaultCause(FaultKind(cur[1]), "", detail="from the status frame")
            level: Literal["INFO", "WARN"] = "WARN" if fault is not None else "INFO"
            out.append(Event(float(t[k]), EventKind.STATE, level, f"{src.name} -> {dst.name}", fault))
        prev = cur
    return out


__all__ = ["NOT_OBSERVABLE", "ObservedTable", "observed_columns", "observed_signals",
           "pose_wheels", "state_events", "tick_gap_s"]
