"""A tick's two commands seen apart on the bus (process mode): a command sent late, after
the program stalled between its two sends, stays in its tick (``cycle.frames`` counts it
as sent) and ``cycle.send_spread`` fails on it; a command never sent still fails
``cycle.frames``. The frames are the controller's own (ODrive Set_Input_Vel and its
status frame) at the times a stalled program would send them."""

from __future__ import annotations

from types import SimpleNamespace

import can
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.can import status as sf
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.config import load_vehicle
from firmware_bridge.states import ControllerState
from hil.checks.always_on import run_checks
from hil.checks.base import CheckContext
from hil.checks.observed_cycle import send_spread_check
from hil.dut.bus_observer import BusObserver
from hil.dut.process.table import observed_signals, tick_gap_s
from hil.record.results import CheckResult
from hil.record.signals import BASE_COLUMNS, Signals

V = load_vehicle("qolo")
T_S = 1.0 / V.motion.rate_hz
TOL_S = 0.004            # the bench config's default observation.delivery_tolerance_s, restated
GAP_S = tick_gap_s(V, TOL_S)
STATUS_EVERY = 10        # a status frame every tenth tick (20 ms at 500 Hz), as the program


def _vel(node: int, t: float) -> can.Message:
    return can.Message(arbitration_id=oc.arbitration_id(node, oc.CMD_SET_INPUT_VEL),
                       is_extended_id=False, data=oc.pack_set_input_vel(0.0), timestamp=t)


def _status(t: float) -> can.Message:
    st_ = sf.ControllerStatus(int(ControllerState.READY), 0, False, False, 0, 0.0, 0.0, 0.0, 0.0)
    return can.Message(arbitration_id=sf.STATUS_FRAME_ID, is_extended_id=False,
                       data=sf.encode_status(st_), timestamp=t)


def _stream(n: int, *, stall_at: int | None = None, stall_s: float = 0.0,
            drop_right_at: int | None = None) -> list[can.Message]:
    """``n`` ticks of a READY controller, left then right 50 us apart; at ``stall_at`` the
    right command goes ``stall_s`` late, and the deadlines passed meanwhile are skipped
    (the scheduler's catch-up); at ``drop_right_at`` the right command is not sent."""
    out: list[can.Message] = []
    shift = 0.0
    for k in range(n):
        t = k * T_S + shift
        if t < (out[-1].timestamp if out else 0.0):
            continue   # a deadline passed while stalled: skipped
        out.append(_vel(0, t))
        t_r = t + 50e-6 + (stall_s if k == stall_at else 0.0)
        if k != drop_right_at:
            out.append(_vel(1, t_r))
        if k % STATUS_EVERY == 0:
            out.append(_status(t_r + 20e-6))
    return out


def _late_tick_stream(n: int, late_at: int, late_s: float) -> list[can.Message]:
    """``n`` ticks of a READY controller on the 2 ms grid; tick ``late_at`` runs
    ``late_s`` late (the deadlines passed meanwhile skipped, the grid kept after it), and
    the scheduler then runs the overdue status task first: the status frame, then the
    tick's commands 0.4 ms later (as a fresh-clone CI's process run showed it, 7.5 ms
    late)."""
    late_t = late_at * T_S + late_s
    out: list[can.Message] = [_status(late_t)]
    for k in range(n):
        t = k * T_S
        if k == late_at:
            t = late_t + 0.4e-3
        elif late_at < k and t < late_t + T_S / 2:
            continue   # a deadline passed while late: skipped
        out += [_vel(0, t), _vel(1, t + 50e-6)]
        if k % STATUS_EVERY == 0 and k != late_at:
            out.append(_status(t + 70e-6))
    return sorted(out, key=lambda m: m.timestamp)


def test_a_late_programs_status_frame_before_its_tick_is_that_ticks() -> None:
    """The status frame a late program sends before its tick's commands belongs to that
    tick: not a row of its own without commands (cycle.frames failed on one such, in
    state READY, in a fresh-clone CI); a status frame no command follows is still one."""
    frames = _late_tick_stream(200, 95, 0.0075)
    res = _judge(frames)
    assert res["cycle.frames"].passed, res["cycle.frames"].detail
    obs = BusObserver(V, GAP_S, split_on_repeat=True, status_rows=True)
    for m in frames:
        obs.on_frame(m)
    ticks = obs.finish()
    assert all(o.frames_left == o.frames_right == 1 for o in ticks)
    late = next(o for o in ticks if o.t_s > 95 * T_S - 1e-9)
    assert late.status_fresh and abs(late.t_s - (95 * T_S + 0.0075 + 0.4e-3)) < 1e-9
    # commands that stop (drives idle): the status frames after them are rows of their own
    idle = BusObserver(V, GAP_S, split_on_repeat=True, status_rows=True)
    for m in [*frames, _status(1.0), _status(1.02)]:
        idle.on_frame(m)
    tail = idle.finish()[-2:]
    assert [(o.t_s, o.frames_left, o.frames_right) for o in tail] == [(1.0, 0, 0), (1.02, 0, 0)]


def _judge(frames: list[can.Message]) -> dict[str, CheckResult]:
    stim = SimpleNamespace(values=np.zeros((1, len(V.channels))))
    judged, _full, spread = observed_signals(
        V, frames, t0_real=0.0, duration_s=10.0, delivery_tolerance_s=TOL_S, stim=stim,
        sent_t_s=[], sent_idx=[], bench_events=[])
    ctx = CheckContext.from_vehicle(V, [], time_tolerance_s=TOL_S)
    out = {r.name: r for r in run_checks(judged, ctx)}
    out["cycle.send_spread"] = send_spread_check(judged, spread, GAP_S)
    return out


def test_the_observer_keeps_a_command_sent_late_in_its_tick() -> None:
    obs = BusObserver(V, GAP_S, split_on_repeat=True)
    for m in (_vel(0, 0.0), _vel(1, 0.012), _vel(0, 0.01205), _vel(1, 0.0121)):
        obs.on_frame(m)
    ticks = obs.finish()
    assert [(o.frames_left, o.frames_right) for o in ticks] == [(1, 1), (1, 1)]
    assert abs(ticks[0].spread_s - 0.012) < 1e-9 and abs(ticks[1].spread_s - 50e-6) < 1e-9
    # the plain observer (a capture of a vehicle) still splits on the gap
    plain = BusObserver(V, GAP_S)
    for m in (_vel(0, 0.0), _vel(1, 0.012)):
        plain.on_frame(m)
    assert [(o.frames_left, o.frames_right) for o in plain.finish()] == [(1, 0), (0, 1)]


def test_a_stall_between_the_sends_fails_the_spread_not_the_frames() -> None:
    res = _judge(_stream(200, stall_at=50, stall_s=0.012))
    assert res["cycle.frames"].passed, res["cycle.frames"].detail
    spread = res["cycle.send_spread"]
    assert spread.verdict == "fail"
    assert spread.t_s is not None and abs(spread.t_s - 50 * T_S) < 1e-6
    assert "12.05 ms after its first" in spread.detail   # the stall + 50 us and "1 of " in spread.detail


def test_a_command_never_sent_still_fails_the_frames() -> None:
    res = _judge(_stream(200, drop_right_at=50))
    frames = res["cycle.frames"]
    assert frames.verdict == "fail" and "0 velocity command frames to the right drive" in frames.detail
    assert "(state READY; 1 bad ticks)" in frames.detail
    assert res["cycle.send_spread"].passed, res["cycle.send_spread"].detail


def test_a_clean_stream_passes_both() -> None:
    res = _judge(_stream(200))
    assert res["cycle.frames"].passed and res["cycle.send_spread"].passed
    assert res["cycle.send_spread"].value is not None and res["cycle.send_spread"].value < 1e-4


def _rows(spread: list[float], states: list[int]) -> Signals:
    n = len(spread)
    cols = {c: np.zeros(n) for c in BASE_COLUMNS}
    cols.update(t_s=np.arange(n) * T_S, state=np.asarray(states, dtype=np.float64),
                cmd_frames_left=np.ones(n), cmd_frames_right=np.ones(n))
    return Signals(columns=cols, adc_channels=())


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 0.05), st.sampled_from(list(ControllerState))),
                min_size=1, max_size=60),
       st.floats(0.0, 0.05))
def test_the_spread_fails_exactly_when_a_judged_tick_is_over(
        rows: list[tuple[float, ControllerState]], cut_from_s: float) -> None:
    spread = [s for s, _ in rows]
    states = [int(x) for _, x in rows]
    cut = [(cut_from_s, cut_from_s + 0.01)]
    res = send_spread_check(_rows(spread, states), np.asarray(spread), GAP_S, cut)
    t = np.arange(len(rows)) * T_S
    live = [x in (ControllerState.WAIT_NEUTRAL, ControllerState.READY, ControllerState.DRIVING)
            for x in states]
    judged = [ok and not (cut_from_s <= ti < cut_from_s + 0.01) for ok, ti in zip(live, t, strict=True)]
    if not any(live):
        assert res.verdict == "not_run"
    elif not any(judged):
        assert res.verdict == "fail" and "no tick" in res.detail
    else:
        over = any(j and s > GAP_S for j, s in zip(judged, spread, strict=True))
        assert res.verdict == ("fail" if over else "pass"), res.detail
        assert res.value == max(s for j, s in zip(judged, spread, strict=True) if j)


def test_a_spread_per_row_is_required() -> None:
    import pytest

    with pytest.raises(ValueError, match="2 command spreads for 3 rows"):
        send_spread_check(_rows([0.0] * 3, [2] * 3), np.zeros(2), GAP_S)
