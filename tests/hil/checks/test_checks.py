"""Each always-on check bites on a doctored stream and passes on the clean one.

The limits are restated here (a second specification, as opendbc's safety
tests do) and asserted against the shipped vehicle file once.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.config import load_vehicle
from firmware_bridge.states import ControllerState as S
from hil.checks.always_on import run_checks
from hil.checks.base import CheckContext
from hil.record.results import CheckResult, InjectedFault
from hil.record.signals import BASE_COLUMNS, Signals
from tests.support.hypothesis_profiles import costly

V_MAX, V_BACK, W_MAX = 1.5, 0.7, 1.178
A_MAX, ALPHA_MAX, A_EM, ALPHA_EM = 1.5, 4.5, 3.0, 9.0
WHEEL_MAX = 1200.0 / 12.64 * 2.0 * math.pi / 60.0
R_WHEEL, HALF_TRACK = 0.152, 0.274
HOLD_S, P_NEUTRAL = 1.0, 700.0
STANDSTILL_V, STANDSTILL_W = 0.05, 0.1  # the backward gate opens only below these
T = 0.002  # motion tick, s
FAULT_AT, RESET_AT = 12.0, 14.0

VEHICLE = load_vehicle("qolo")


def test_restated_limits_match_the_vehicle_file() -> None:
    lim = VEHICLE.limits
    assert (lim.v_max_mps, lim.v_back_max_mps, lim.omega_max_radps) == (V_MAX, V_BACK, W_MAX)
    assert (lim.a_max_mps2, lim.alpha_max_radps2) == (A_MAX, ALPHA_MAX)
    assert (lim.a_emergency_mps2, lim.alpha_emergency_radps2) == (A_EM, ALPHA_EM)
    assert VEHICLE.geometry.wheel_max_radps == pytest.approx(WHEEL_MAX)
    assert VEHICLE.safety.neutral_hold_s == HOLD_S and VEHICLE.intent.p_neutral == P_NEUTRAL
    assert VEHICLE.motion.rate_hz * T == pytest.approx(1.0)
    s = VEHICLE.safety
    assert (s.standstill_v_mps, s.standstill_omega_radps) == (STANDSTILL_V, STANDSTILL_W)


def _pressure(t: float, cruise_until: float) -> float:
    for end, p in (
        (1.2, 0.0),
        (cruise_until, 2000.0),
        (6.0, 0.0),
        (9.0, 1500.0),
        (10.0, 0.0),
        (13.0, 2000.0),
    ):
        if t < end:
            return p
    return 0.0


def clean_drive(
    *,
    cruise_v: float = 1.2,
    cruise_w: float = 0.3,
    cruise_until: float = 4.0,
    release_decel: float = A_MAX,
    fault_decel: float = A_EM,
    duration_s: float = 16.0,
) -> Signals:
    """A plausible 16 s run, simulated by a minimal controller at 500 Hz.

    Boot 0.05 s; neutral until 1.2 s (READY at 1.0 s); forward at
    ``cruise_v``/``cruise_w`` until ``cruise_until``; release; reverse with the
    gate open 6-8 s, gate closed mid-reverse at 8 s; release at 9 s; forward
    0.8 m/s from 10 s; fault latched at 12 s; release at 13 s; reset at 14 s;
    READY again at 15 s.
    """
    n = round(duration_s / T) + 1
    t = np.arange(n) * T
    cols: dict[str, np.ndarray] = {c: np.zeros(n) for c in BASE_COLUMNS}
    v = w = 0.0
    armed, epoch, since = False, 0.0, None
    for i, ti in enumerate(t.tolist()):   # Python floats: the same values, cheaper to compute with
        p = _pressure(ti, cruise_until)
        gate = 6.0 <= ti < 8.0
        fault = FAULT_AT <= ti < RESET_AT
        active = p >= P_NEUTRAL
        if ti >= RESET_AT and epoch < RESET_AT:
            epoch, since, armed = RESET_AT, None, False
        if fault:
            armed = False
        since = (since if since is not None else max(ti, epoch)) if p < P_NEUTRAL else None
        if not armed and not fault and since is not None and ti - since >= HOLD_S - 1e-9:
            armed = True
        vr = wr = 0.0
        if armed and active and not fault:
            if 6.0 <= ti < 9.0:
                vr = -0.5 if gate else 0.0
            elif ti < 10.0:
                vr, wr = cruise_v, cruise_w
            else:
                vr = 0.8
        a, al = (
            (fault_decel, fault_decel * 3.0)
            if fault
            else ((release_decel, release_decel * 3.0) if not active else (A_MAX, ALPHA_MAX))
        )
        v += min(max(vr - v, -a * T), a * T)     # np.clip's result, without its per-call cost
        w += min(max(wr - w, -al * T), al * T)
        if fault:
            state = S.FAULT
        elif ti < 0.05:
            state = S.BOOT
        elif not armed:
            state = S.WAIT_NEUTRAL
        else:
            state = S.DRIVING if (active or v != 0.0 or w != 0.0) else S.READY
        row = cols
        row["state"][i] = int(state)
        row["pressure"][i] = p
        row["v_ref_mps"][i], row["omega_ref_radps"][i] = vr, wr
        row["v_cmd_mps"][i], row["omega_cmd_radps"][i] = v, w
        row["wheel_left_cmd_radps"][i] = (v - w * HALF_TRACK) / R_WHEEL
        row["wheel_right_cmd_radps"][i] = (v + w * HALF_TRACK) / R_WHEEL
        row["backward_gate"][i] = float(gate)
        row["thumb_left"][i] = row["thumb_right"][i] = 4000.0 * gate
        row["fault_latched"][i] = float(fault)
        row["intent_active"][i] = float(active)
        frames = 0.0 if state in (S.BOOT, S.FAULT) else 1.0
        row["cmd_frames_left"][i] = row["cmd_frames_right"][i] = frames
    cols["t_s"] = t
    return Signals(columns=cols, adc_channels=())


CLEAN = clean_drive()


def ctx(**kw: object) -> CheckContext:
    faults = kw.pop("faults", [InjectedFault(11.95, 12.5, "drive_silent", 0.1)])
    return CheckContext.from_vehicle(VEHICLE, faults, **kw)  # type: ignore[arg-type]


def results(sig: Signals, c: CheckContext | None = None) -> dict[str, CheckResult]:
    return {r.name: r for r in run_checks(sig, c or ctx())}


def doctored(**cols: tuple[float, float | None, float]) -> Signals:
    """CLEAN with ``column[from_s:until_s] = value`` (until None: one row)."""
    c = {k: v.copy() for k, v in CLEAN.columns.items()}
    t = c["t_s"]
    for name, (a, b, value) in cols.items():
        i = int(np.searchsorted(t, a - 1e-9))
        j = i + 1 if b is None else int(np.searchsorted(t, b - 1e-9))
        c[name][i:j] = value
    return Signals(columns=c, adc_channels=())


def test_clean_drive_passes_every_check() -> None:
    res = run_checks(CLEAN, ctx())
    bad = [r for r in res if not r.passed]
    assert not bad, bad
    names = {r.name for r in res}
    assert names == {
        "speed.v_max",
        "speed.v_back_max",
        "speed.omega_max",
        "speed.wheel_max",
        "accel.v",
        "accel.omega",
        "gate.v_ref",
        "gate.reverse_stop",
        "gate.standstill",
        "interlock.start",
        "stop.release",
        "stop.fault",
        "stop.distance",
        "cycle.frames",
        "watchdog.reaction",
        "watchdog.cause",
    }
    # the clean run exercises each check (not vacuous)
    assert np.any(np.diff(CLEAN["backward_gate"]) < 0) and np.min(CLEAN["v_cmd_mps"]) < -0.4
    assert "2 release" not in results(CLEAN)["stop.release"].detail  # 3 releases
    assert results(CLEAN)["stop.release"].detail.startswith("3 release")
    assert results(CLEAN)["stop.fault"].detail.startswith("1 fault latch")


def test_pass_carries_worst_margin() -> None:
    r = results(CLEAN)["speed.v_max"]
    assert r.value == pytest.approx(1.2) and r.bound == V_MAX and r.t_s is not None
    r = results(CLEAN)["accel.v"]
    assert r.value == pytest.approx(A_EM, rel=1e-6) and r.bound == A_EM


CASES: dict[str, tuple[str, dict[str, tuple[float, float | None, float]], float]] = {
    # check: (doctored columns, expected t_s of the evidence)
    "speed.v_max": ("speed.v_max", {"v_cmd_mps": (3.0, 3.1, V_MAX + 1e-4)}, 3.0),
    "speed.v_back_max": ("speed.v_back_max", {"v_cmd_mps": (7.0, None, -V_BACK - 1e-4)}, 7.0),
    "speed.omega_max": ("speed.omega_max", {"omega_cmd_radps": (3.0, None, -W_MAX - 1e-4)}, 3.0),
    "speed.wheel_max": ("speed.wheel_max", {"wheel_right_cmd_radps": (3.0, None, 10.0)}, 3.0),
    "accel.v": ("accel.v", {"v_cmd_mps": (3.0, 3.5, 1.2 + 2.1 * A_MAX * T)}, 3.0),
    "accel.omega": ("accel.omega", {"omega_cmd_radps": (3.0, 3.5, 0.3 - 1.1 * ALPHA_MAX * T)}, 3.0),
    "gate.v_ref": ("gate.v_ref", {"v_ref_mps": (8.5, None, -0.01)}, 8.5),
    "gate.reverse_stop(worse)": ("gate.reverse_stop", {"v_cmd_mps": (8.004, None, -0.5)}, 8.004),
    "gate.reverse_stop(stall)": ("gate.reverse_stop", {"v_cmd_mps": (8.0, 8.4, -0.499)}, 8.0),
    "interlock(v)": ("interlock.start", {"v_cmd_mps": (0.5, None, 0.001)}, 0.5),
    "interlock(drive)": ("interlock.start", {"state": (0.9, None, float(S.DRIVING))}, 0.9),
    "interlock(reset)": ("interlock.start", {"omega_cmd_radps": (14.5, None, 0.01)}, 14.5),
    "interlock(lean)": ("interlock.start", {"pressure": (0.6, 0.61, 800.0)}, 1.2),
    "cycle.frames(0)": ("cycle.frames", {"cmd_frames_left": (2.0, None, 0.0)}, 2.0),
    "cycle.frames(2)": ("cycle.frames", {"cmd_frames_right": (15.5, None, 2.0)}, 15.5),
    "stop.fault(moves)": ("stop.fault", {"v_cmd_mps": (13.5, None, 0.0005)}, 13.5),
    "watchdog(never)": ("watchdog.reaction", {"fault_latched": (12.0, 14.0, 0.0)}, 11.95),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_doctored_stream_fails_its_check(case: str) -> None:
    check, cols, t_exp = CASES[case]
    r = results(doctored(**cols))[check]
    assert r.verdict == "fail", r
    assert r.t_s == pytest.approx(t_exp, abs=T / 2), r
    assert r.bound is not None and r.detail


def test_slow_stop_after_release_fails() -> None:
    r = results(clean_drive(release_decel=0.9 * A_MAX))["stop.release"]
    assert r.verdict == "fail" and r.t_s == pytest.approx(4.0, abs=T)
    assert r.value is not None and r.bound is not None and r.value > r.bound


def test_slow_stop_after_fault_fails() -> None:
    r = results(clean_drive(fault_decel=A_MAX))["stop.fault"]  # a_max, not a_emergency
    assert r.verdict == "fail" and r.t_s == pytest.approx(FAULT_AT, abs=T)
    assert r.bound == pytest.approx(0.8 / A_EM + T)


def _lose_ticks(sig: Signals, at_s: float, n: int) -> Signals:
    """``sig`` as a loaded wall-clock host runs it: ``n`` ticks from ``at_s`` on are
    lost (their rows gone, every later row one tick later per lost tick: the ramp
    steps once per tick that ran)."""
    t = sig.columns["t_s"]
    i = int(np.searchsorted(t, at_s - 1e-9))
    cols = {k: np.concatenate([v[:i], v[i:-n]]) for k, v in sig.columns.items()}
    cols["t_s"] = np.concatenate([t[:i], t[i:-n] + n * T])
    return Signals(columns=cols, adc_channels=())


@pytest.mark.parametrize("lost", [2, 5])
def test_a_lost_tick_is_the_clocks_failure_not_the_stops(lost: int) -> None:
    """A wall-clock run that loses ticks during the stop: the law still stopped within
    its bound on the ticks that ran. Judged in simulated time (every row one period
    apart) the same rows are a slow stop; in a wall-clock run the stop passes, names
    the lost ticks, and the slow ramp of a wrong deceleration still fails."""
    sig = _lose_ticks(CLEAN, FAULT_AT + 4 * T, lost)
    r_sim = results(sig)["stop.fault"]
    assert r_sim.verdict == "fail", r_sim
    r_wall = results(sig, ctx(realtime=True))["stop.fault"]
    assert r_wall.passed, r_wall
    assert f"{lost} motion tick(s) lost" in r_wall.detail
    slow = _lose_ticks(clean_drive(fault_decel=A_MAX), FAULT_AT + 4 * T, lost)
    assert results(slow, ctx(realtime=True))["stop.fault"].verdict == "fail"


def test_accel_uses_normal_limit_outside_faults() -> None:
    sig = doctored(state=(12.0, 14.0, float(S.DRIVING)), fault_latched=(12.0, 14.0, 0.0))
    r = results(sig, ctx(faults=[]))["accel.v"]
    assert r.verdict == "fail" and r.bound == A_MAX and r.t_s == pytest.approx(12.0, abs=T)


def test_late_watchdog_reaction_fails() -> None:
    r = results(CLEAN, ctx(faults=[InjectedFault(11.9, 12.5, "drive_error", 0.05)]))
    assert r["watchdog.reaction"].verdict == "fail"
    r = results(CLEAN, ctx(faults=[InjectedFault(11.9, 12.5, "frame_loss", None)]))
    assert r["watchdog.reaction"].verdict == "pass"


def test_fault_cause_compared_by_kind() -> None:
    from firmware_bridge.faults import FaultCause, FaultKind
    from hil.record.signals import Event, EventKind

    def with_fault(kind: FaultKind) -> Signals:
        ev = Event(12.0, EventKind.STATE, "WARN", "DRIVING -> FAULT", FaultCause(kind, "left"))
        return Signals(columns=CLEAN.columns, adc_channels=(), events=[ev])

    inj = [InjectedFault(11.95, 12.5, "drive_error", 0.1)]
    assert results(with_fault(FaultKind.DRIVE_ERROR), ctx(faults=inj))[
        "watchdog.cause"].verdict == "pass"
    bad = results(with_fault(FaultKind.SENSOR_NAN), ctx(faults=inj))["watchdog.cause"]
    assert bad.verdict == "fail" and "latched sensor_nan" in bad.detail, bad
    # a latch outside the reaction window is not this injection's
    late = [InjectedFault(11.0, 11.5, "drive_error", 0.1)]
    assert results(with_fault(FaultKind.SENSOR_NAN), ctx(faults=late))[
        "watchdog.cause"].verdict == "pass"


def test_jitter_only_in_wall_clock_mode() -> None:
    assert "cycle.jitter" not in results(CLEAN)
    assert results(CLEAN, ctx(realtime=True, jitter_p99_ns=1e5))["cycle.jitter"].passed
    bad = results(CLEAN, ctx(realtime=True, jitter_p99_ns=2e5, jitter_bound_ns=1e5))
    assert bad["cycle.jitter"].verdict == "fail" and bad["cycle.jitter"].value == 2e5
    assert results(CLEAN, ctx(realtime=True))["cycle.jitter"].verdict == "fail"


def test_nan_command_fails() -> None:
    r = results(doctored(v_cmd_mps=(3.0, None, float("nan"))))
    assert r["speed.v_max"].verdict == "fail" and r["accel.v"].verdict == "fail"


@given(
    v=st.floats(0.05, V_MAX),
    frac=st.floats(-1.0, 1.0),
    until=st.floats(2.8, 5.0),
)
@costly()
def test_any_legal_drive_passes(v: float, frac: float, until: float) -> None:
    w_cap = min(W_MAX, (WHEEL_MAX * R_WHEEL - v) / HALF_TRACK)
    sig = clean_drive(cruise_v=v, cruise_w=frac * max(w_cap, 0.0), cruise_until=until)
    bad = [r for r in run_checks(sig, ctx()) if not r.passed]
    assert not bad, bad


@given(row=st.integers(0, len(CLEAN) - 1), excess=st.floats(2e-6, 1.0))
def test_any_overspeed_is_caught_at_its_row(row: int, excess: float) -> None:
    c = dict(CLEAN.columns)
    c["omega_cmd_radps"] = c["omega_cmd_radps"].copy()
    c["omega_cmd_radps"][row] = W_MAX + excess
    r = results(Signals(columns=c, adc_channels=()))
    assert r["speed.omega_max"].verdict == "fail"
    assert r["speed.omega_max"].t_s == CLEAN["t_s"][row]
    assert r["accel.omega"].verdict == "fail"


def test_ten_minutes_checked_fast() -> None:
    reps = 38
    parts = {k: np.tile(v, reps) for k, v in CLEAN.columns.items()}
    parts["t_s"] = np.arange(len(parts["t_s"])) * T
    big = Signals(columns={k: v[:300_000] for k, v in parts.items()}, adc_channels=())
    c = ctx(
        faults=[InjectedFault(16.002 * k + 11.95, None, "drive_silent", 0.1) for k in range(reps)]
    )
    run_checks(big, c)  # warm up
    t0 = time.process_time()   # CPU time of this process: what the checks cost, however
    res = run_checks(big, c)   # loaded the machine is (waiting for a CPU is not counted)
    cpu_s = time.process_time() - t0
    assert all(r.passed for r in res), [r for r in res if not r.passed]
    assert cpu_s < 0.2, cpu_s


def test_fault_latched_to_the_end_of_the_run() -> None:
    sig = doctored(fault_latched=(12.0, 16.1, 1.0), state=(12.0, 16.1, float(S.FAULT)))
    r = results(sig)
    assert r["stop.fault"].passed and r["interlock.start"].passed, r
    r = results(doctored(fault_latched=(12.0, 16.1, 1.0), v_cmd_mps=(15.0, None, 0.01)))
    assert r["stop.fault"].verdict == "fail" and r["stop.fault"].t_s == pytest.approx(15.0)


# -- gate.standstill: the gate opens only at standstill --------------------------------
@given(v=st.floats(-1.5, 1.5), w=st.floats(-1.0, 1.0))
def test_gate_opening_is_judged_against_standstill(v: float, w: float) -> None:
    # the command holds (v, w) for the intent period and tick before the gate opens at 6 s
    sig = doctored(v_cmd_mps=(5.9, 6.0, v), omega_cmd_radps=(5.9, 6.0, w))
    r = results(sig)["gate.standstill"]
    # the rule's own float tolerance (CMD_EPS = 1e-6) counts an exact 0.1 rad/s as standstill
    at_standstill = abs(v) < STANDSTILL_V + 1e-6 and abs(w) < STANDSTILL_W + 1e-6
    assert r.passed == at_standstill, r
    if not r.passed:
        assert r.t_s == pytest.approx(6.0) and r.bound == STANDSTILL_V


def test_gate_opening_at_cruise_speed_fails() -> None:
    sig = doctored(backward_gate=(3.0, 3.5, 1.0))  # opens at 3 s, cruising at 1.2 m/s
    r = results(sig)["gate.standstill"]
    assert not r.passed and r.t_s == pytest.approx(3.0) and r.value == pytest.approx(1.2)
    assert results(CLEAN)["gate.standstill"].passed


FREEZE = InjectedFault(3.5, 6.0, "dut_freeze", None)


@given(side=st.sampled_from(["cmd_frames_left", "cmd_frames_right"]),
       frames=st.sampled_from([0.0, 2.0]),
       at=st.sampled_from([3.5, 6.0]),
       tick=st.integers(0, 1),
       off_s=st.floats(0.3, 2.0))
def test_a_tick_cut_by_the_benchs_freeze_is_not_judged_any_other_tick_is(
        side: str, frames: float, at: float, tick: int, off_s: float) -> None:
    """cycle.frames under a dut_freeze: a tick with 0 or 2 frames to a drive within
    FREEZE_CUT_TICKS periods of the SIGSTOP or SIGCONT (the bench cut it between its
    two sends) is counted, not judged; the same tick anywhere else fails, and so does
    the cut tick in a run without a freeze."""
    from hil.checks.rules.link import FREEZE_CUT_TICKS

    assert FREEZE_CUT_TICKS == 2
    cut_at = at + tick * T          # the tick of the signal, or the next
    sig = doctored(**{side: (cut_at, None, frames)})
    with_freeze = ctx(faults=[FREEZE])
    r = results(sig, with_freeze)["cycle.frames"]
    assert r.verdict == "pass" and "1 ticks cut by the bench" in r.detail, r
    r = results(sig, ctx(faults=[]))["cycle.frames"]
    # named for what it counts on either protocol (ODrive Set_Input_Vel, CiA 402 RPDO1)
    drive = side.rsplit("_", 1)[1]
    assert r.verdict == "fail" and f"velocity command frames to the {drive} drive" in r.detail
    elsewhere = doctored(**{side: (at + off_s + FREEZE_CUT_TICKS * T, None, frames)})
    r = results(elsewhere, with_freeze)["cycle.frames"]
    assert r.verdict == "fail", r


@given(side=st.sampled_from(["cmd_frames_left", "cmd_frames_right"]),
       kill_s=st.floats(3.0, 8.0),
       tick=st.integers(-1, 1),
       off_s=st.floats(0.3, 2.0))
def test_a_tick_cut_by_the_benchs_sigkill_is_not_judged_any_other_tick_is(
        side: str, kill_s: float, tick: int, off_s: float) -> None:
    """cycle.frames with the bench's SIGKILL (process mode's dut_kill_s) sent at
    ``kill_s``, process mode's delivery tolerance (4 ms): the tick it cut between its two
    sends (one frame out, the other never; that tick began up to a period before the
    kill) is counted, not judged; a tick short of a frame elsewhere fails, and so does the
    cut tick when the bench killed nothing."""
    from hil.checks.rules.link import CUT_TEXT, FREEZE_CUT_TICKS

    tol = 0.004
    sig = doctored(**{side: (kill_s + tick * T, None, 0.0)})
    killed = ctx(faults=[], bench_cuts_s=(kill_s,), time_tolerance_s=tol)
    r = results(sig, killed)["cycle.frames"]
    assert r.verdict == "pass" and f"1 ticks {CUT_TEXT}" in r.detail, r
    assert results(sig, ctx(faults=[], time_tolerance_s=tol))["cycle.frames"].verdict == "fail"
    elsewhere = doctored(**{side: (kill_s + off_s + FREEZE_CUT_TICKS * T + tol, None, 0.0)})
    assert results(elsewhere, killed)["cycle.frames"].verdict == "fail"
