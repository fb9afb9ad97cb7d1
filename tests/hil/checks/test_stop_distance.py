"""``stop.distance``: the plant's distance and time to standstill after each stop.

The bounds are restated here (a second specification): after a fault a command
ramps down at the emergency deceleration and a drive following it with a
first-order lag of at most ``LAG_S`` rolls at most ``v²/(2 a_em) + v T + v (LAG_S +
FEEDBACK_S) + min(v, a_em LAG_S) COAST_S + MARGIN_M``; a slower stop that rolls
further fails. The synthetic plant below integrates its pose as the rig does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from firmware_bridge.config import load_vehicle
from firmware_bridge.faults import FaultCause, FaultKind
from hil.checks.always_on import run_checks
from hil.checks.base import CheckContext
from hil.checks.bench import BenchParams
from hil.checks.stopping import StoppingParams
from hil.record.results import CheckResult
from hil.record.signals import BASE_COLUMNS, Event, EventKind, Signals

VEHICLE = load_vehicle("qolo")
A_EM, ALPHA_EM, A_MAX = 3.0, 9.0, 1.5
T, T_I = 0.002, 1.0 / 150
STANDSTILL_V = 0.05
LAG_S, FEEDBACK_S, COAST_S, MARGIN_M = 0.05, 0.02, 0.6, 0.005
WATCHDOG_S = 0.1
FAULT_AT = 2.0


def test_restated_bounds_match_the_shipped_defaults() -> None:
    lim, p = VEHICLE.limits, StoppingParams()
    assert (lim.a_emergency_mps2, lim.alpha_emergency_radps2, lim.a_max_mps2) == (
        A_EM, ALPHA_EM, A_MAX)
    assert VEHICLE.safety.standstill_v_mps == STANDSTILL_V
    assert VEHICLE.drive.command_watchdog_s == WATCHDOG_S
    assert (p.drive_lag_s, p.feedback_delay_s, p.coast_time_constant_s,
            p.distance_margin_m) == (LAG_S, FEEDBACK_S, COAST_S, MARGIN_M)


def fault_bound_m(v: float) -> float:
    return (v * v / (2 * A_EM) + v * T + v * (LAG_S + FEEDBACK_S)
            + min(v, A_EM * LAG_S) * COAST_S + MARGIN_M)


def stop_run(v0: float, decel: float, lag_s: float, *, fault: bool = True,
             coast_after: bool = False, duration_s: float = 6.0) -> Signals:
    """Cruise at ``v0`` (m/s) straight ahead, then at FAULT_AT a fault latches (or the
    rider releases) and the command ramps to zero at ``decel``; the plant follows
    with a first-order lag ``lag_s`` (coasting with COAST_S/2 once the command is zero
    when ``coast_after``); its pose is integrated row by row."""
    n = round(duration_s / T) + 1
    t = np.arange(n) * T
    cols = {c: np.zeros(n) for c in BASE_COLUMNS}
    v_c = v_p = x = 0.0
    for i, ti in enumerate(t):
        stopping = ti >= FAULT_AT
        if stopping and ti > FAULT_AT:  # the command holds for the latch's own tick
            v_c = max(0.0, v_c - decel * T)
        elif not stopping:
            v_c = v0
        tau = 0.5 * COAST_S if (coast_after and stopping and v_c == 0.0) else lag_s
        target = 0.0 if tau != lag_s else v_c
        v_p += (target - v_p) * -math.expm1(-T / tau)
        x += v_p * T
        cols["v_cmd_mps"][i] = v_c
        cols["x_m"][i] = x
        cols["fault_latched"][i] = float(fault and stopping)
        cols["intent_active"][i] = float(not stopping)
    cols["t_s"] = t
    return Signals(columns=cols, adc_channels=())


def judged(sig: Signals, kind: FaultKind = FaultKind.SENSOR_NAN, *,
           ticks_run_clock: bool = False) -> CheckResult:
    sig.events.append(Event(FAULT_AT, EventKind.STATE, "ERROR", "fault", FaultCause(kind)))
    ctx = CheckContext.from_vehicle(VEHICLE, ticks_run_clock=ticks_run_clock)
    return next(r for r in run_checks(sig, ctx) if r.name == "stop.distance")


def with_lost_ticks(sig: Signals, at_s: float, k: int) -> Signals:
    """``sig`` as a wall-clock loop that lost ``k`` motion ticks at ``at_s``: the rows
    from there on come ``k`` periods later, and the plant rolled on meanwhile at its
    speed over the row before (the controller's ramp paused: no tick ran)."""
    cols = {c: np.array(sig[c], dtype=float) for c in sig.columns}
    t, x = cols["t_s"], cols["x_m"]
    j = int(np.searchsorted(t, at_s))
    v_then = (x[j - 1] - x[j - 2]) / T
    t[j:] += k * T
    x[j:] += v_then * k * T
    return Signals(columns=cols, adc_channels=())


def rolled_m(sig: Signals) -> float:
    """Distance from the fault to the first row below standstill speed (m)."""
    x, t = sig["x_m"], sig["t_s"]
    i0 = int(np.searchsorted(t, FAULT_AT))
    v = np.diff(x, prepend=x[0]) / T
    stop = i0 + int(np.flatnonzero(np.abs(v[i0:]) < STANDSTILL_V)[0])
    return float(x[stop] - x[i0])


@given(v0=st.floats(0.05, 1.5), lag_s=st.floats(0.002, LAG_S), coast=st.booleans())
def test_a_stop_at_the_emergency_deceleration_is_within_bounds(v0: float, lag_s: float,
                                                               coast: bool) -> None:
    sig = stop_run(v0, A_EM, lag_s, coast_after=coast)
    r = judged(sig)
    assert r.verdict == "pass", r
    assert r.value == pytest.approx(rolled_m(sig), abs=1e-9)
    assert r.bound == pytest.approx(fault_bound_m(v0), rel=1e-6)


@given(v0=st.floats(0.3, 1.5), slow=st.floats(0.15, 0.9), lag_s=st.floats(0.002, LAG_S))
def test_a_stop_that_rolls_past_the_bound_fails(v0: float, slow: float, lag_s: float) -> None:
    sig = stop_run(v0, A_EM * slow, lag_s)
    assume(rolled_m(sig) > fault_bound_m(v0) + 1e-6)
    r = judged(sig)
    assert r.verdict == "fail", r
    assert r.value == pytest.approx(rolled_m(sig), abs=1e-9) and r.t_s == FAULT_AT
    assert "rolled" in r.detail


def test_the_sweep_reaches_both_sides_of_the_bound() -> None:
    # the failing property is not vacuous: a quarter of a_em from 1.2 m/s rolls past it
    assert rolled_m(stop_run(1.2, A_EM / 4, LAG_S)) > fault_bound_m(1.2)
    assert rolled_m(stop_run(1.2, A_EM, LAG_S)) < fault_bound_m(1.2)


def test_a_drive_fault_is_judged_as_coasting_after_the_drive_watchdog() -> None:
    # a wheel out of the controller's hands: it holds its command until its watchdog
    sig = stop_run(1.0, A_EM / 4, LAG_S)
    assert judged(stop_run(1.0, A_EM / 4, LAG_S)).verdict == "fail"
    r = judged(sig, FaultKind.DRIVE_ERROR)
    bound = 1.0 * (T + WATCHDOG_S + COAST_S + LAG_S + FEEDBACK_S) + MARGIN_M
    assert r.verdict == "pass" and r.bound == pytest.approx(bound)


def test_a_release_is_judged_at_a_max() -> None:
    ok = judged(stop_run(1.0, A_MAX, 0.03, fault=False))
    assert ok.verdict == "pass" and "release at t = 2 s" in ok.detail
    bad = judged(stop_run(1.0, A_MAX / 4, 0.03, fault=False))
    assert bad.verdict == "fail" and bad.detail.startswith("release at t = 2 s")


def test_a_plant_still_rolling_past_its_time_bound_at_the_end_fails() -> None:
    sig = stop_run(1.0, 0.2, 0.03, duration_s=3.5)  # 5 s to stop, the run ends at 3.5 s
    r = judged(sig)
    assert r.verdict == "fail" and "not at standstill by the end" in r.detail
    short = judged(stop_run(1.0, A_EM, 0.03, duration_s=FAULT_AT + 0.1))
    assert short.verdict == "pass" and "still rolling when the run ended" in short.detail


def test_no_stop_and_no_motion_pass_with_nothing_to_judge() -> None:
    sig = stop_run(0.0, A_EM, 0.03)
    r = judged(sig)
    assert r.verdict == "pass" and r.value == 0.0


def test_a_bench_config_sets_the_bounds_and_refuses_a_bad_key(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from firmware_bridge.errors import ConfigError
    from hil.checks.bench import load_bench_params

    f = tmp_path / "bench.yaml"
    f.write_text("stopping: {drive_lag_s: 0.2, distance_margin_m: 0.0}\n")
    p = load_bench_params(f)
    assert isinstance(p, BenchParams) and p.stopping.drive_lag_s == 0.2
    f.write_text("stopping: {drive_lag: 0.2}\n")
    with pytest.raises(ConfigError, match="drive_lag"):
        load_bench_params(f)
    f.write_text("stopping: {drive_lag_s: -1}\n")
    with pytest.raises(ConfigError, match="drive_lag_s"):
        load_bench_params(f)


#: ticks a stop may lose to the host in the tests below, and the moment (s after the stop)
LOST_TICKS, LOST_AFTER_S = 60, 0.1


def test_a_stop_is_judged_on_the_ticks_that_ran_in_a_wall_clock_run() -> None:
    """The loop lost ticks during a release's ramp: the drives rolled on at the last
    command, 0.12 s of the host's. A wall-clock run's check does not count that distance
    (the host's failure, cycle.jitter's) and names it; in simulated time, where no tick
    is ever lost, the same rows fail, as they must."""
    whole = stop_run(1.0, A_MAX, 0.03, fault=False)
    lost = with_lost_ticks(whole, FAULT_AT + LOST_AFTER_S, LOST_TICKS)
    base = judged(whole)
    assert base.verdict == "pass"
    raw = judged(with_lost_ticks(whole, FAULT_AT + LOST_AFTER_S, LOST_TICKS))
    assert raw.verdict == "fail", raw   # 0.1 m more than the ramp allows
    assert "not counted" not in raw.detail
    rolled_meanwhile_m = float(lost["x_m"][-1] - whole["x_m"][-1])
    assert rolled_meanwhile_m > 0.1
    assert raw.value == pytest.approx(base.value + rolled_meanwhile_m, abs=1e-9)
    ran = judged(lost, ticks_run_clock=True)
    assert ran.verdict == "pass", ran
    assert ran.value == pytest.approx(base.value, abs=1e-3)
    assert ran.bound == pytest.approx(base.bound)
    assert "m rolled in motion ticks lost by the host during the stops not counted" in ran.detail


def test_a_stop_too_slow_on_the_ticks_that_ran_still_fails() -> None:
    """Lost ticks are taken out, nothing else: a ramp at a quarter of a_max fails on the
    ticks-run clock too, and its detail names what was taken out."""
    slow = with_lost_ticks(stop_run(1.0, A_MAX / 4, 0.03, fault=False),
                           FAULT_AT + LOST_AFTER_S, LOST_TICKS)
    r = judged(slow, ticks_run_clock=True)
    assert r.verdict == "fail" and r.detail.startswith("release at t = 2 s"), r
    assert "not counted" in r.detail


@given(v0=st.floats(0.05, 1.5), decel=st.floats(A_EM / 4, A_EM), lag_s=st.floats(0.002, LAG_S),
       fault=st.booleans())
def test_without_lost_ticks_the_ticks_run_clock_changes_nothing(
        v0: float, decel: float, lag_s: float, fault: bool) -> None:
    sig = stop_run(v0, decel, lag_s, fault=fault)
    a, b = judged(sig), judged(stop_run(v0, decel, lag_s, fault=fault), ticks_run_clock=True)
    assert (a.verdict, a.detail, a.value, a.bound, a.t_s) == (
        b.verdict, b.detail, b.value, b.bound, b.t_s)
