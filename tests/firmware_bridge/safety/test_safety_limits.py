"""Motion limits (safety stage 5, 500 Hz): speed, acceleration, wheel speed.

Limits declared again from docs/design.md, the reference vehicle and checked against the vehicle file;
the acceleration bound is checked between consecutive ticks for random target
sequences, including the wheel-limit scaling (which acts on the target, so it
can never make the output jump).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.config import load_vehicle
from firmware_bridge.kinematics import wheel_speeds
from firmware_bridge.safety import MotionLimiter, motion_period_ns

# docs/design.md, the reference vehicle, restated independently.
V_MAX_MPS = 1.5
V_BACK_MAX_MPS = 0.7
OMEGA_MAX_RADPS = 1.178          # 4.124 / 3.5
A_MAX_MPS2 = 1.5
ALPHA_MAX_RADPS2 = 4.5
A_EMERGENCY_MPS2 = 3.0           # vehicle file: twice a_max
ALPHA_EMERGENCY_RADPS2 = 9.0
WHEEL_RADIUS_M = 0.152
TRACK_M = 0.548
WHEEL_MAX_RADPS = 1200.0 / 60.0 * 2.0 * math.pi / 12.64
MOTION_HZ = 500
DT_S = 1.0 / MOTION_HZ
EPS = 1e-12

VEHICLE = load_vehicle("qolo")
# A second vehicle where the wheel limit binds harder and α·track/2 > a, so the
# per-axis step can leave the wheel-feasible set (the limiter's fallback path).
STIFF = VEHICLE.model_copy(update={
    "limits": VEHICLE.limits.model_copy(update={
        "alpha_max_radps2": 40.0, "alpha_emergency_radps2": 80.0}),
    "geometry": VEHICLE.geometry.model_copy(update={"motor_rpm_max": 900.0}),
})


@pytest.mark.parametrize("name", ["qolo", "qolo_row8", "qolo_matrix"])
def test_vehicle_file_agrees(name: str) -> None:
    v = load_vehicle(name)
    lim = v.limits
    assert (lim.v_max_mps, lim.v_back_max_mps) == (V_MAX_MPS, V_BACK_MAX_MPS)
    assert lim.omega_max_radps == OMEGA_MAX_RADPS
    assert (lim.a_max_mps2, lim.alpha_max_radps2) == (A_MAX_MPS2, ALPHA_MAX_RADPS2)
    assert (lim.a_emergency_mps2, lim.alpha_emergency_radps2) == (
        A_EMERGENCY_MPS2, ALPHA_EMERGENCY_RADPS2)
    assert v.geometry.wheel_max_radps == pytest.approx(WHEEL_MAX_RADPS)
    assert v.motion.rate_hz == MOTION_HZ
    assert MotionLimiter.from_config(v).period_ns == round(DT_S * 1e9)


def test_period_rounds_down() -> None:
    assert motion_period_ns(500) == 2_000_000
    assert motion_period_ns(150) == 6_666_666


def run(lim: MotionLimiter, v: float, w: float, n: int):
    out = None
    for _ in range(n):
        out = lim.step(v, w)
    return out


def test_speed_limit_dense_sweep() -> None:
    n = 241
    sweep = [-1.5 * V_BACK_MAX_MPS + (1.3 * V_MAX_MPS + 1.5 * V_BACK_MAX_MPS) * i / (n - 1)
             for i in range(n)]
    assert min(sweep) < -V_BACK_MAX_MPS and max(sweep) > V_MAX_MPS
    settle = math.ceil(2 * V_MAX_MPS / (A_MAX_MPS2 * DT_S)) + 2
    for v in sweep:
        out = run(MotionLimiter.from_config(VEHICLE), v, 0.0, settle)
        assert out.v_mps == pytest.approx(min(max(v, -V_BACK_MAX_MPS), V_MAX_MPS), abs=EPS)
        assert out.wheel_scale == 1.0  # straight ahead at v_max is within the wheel limit


def test_omega_limit_dense_sweep() -> None:
    sweep = [-2.0 + 4.0 * i / 200 for i in range(201)]
    assert min(sweep) < -OMEGA_MAX_RADPS and max(sweep) > OMEGA_MAX_RADPS
    settle = math.ceil(2 * OMEGA_MAX_RADPS / (ALPHA_MAX_RADPS2 * DT_S)) + 2
    for w in sweep:
        out = run(MotionLimiter.from_config(VEHICLE), 0.0, w, settle)
        assert out.omega_radps == pytest.approx(
            min(max(w, -OMEGA_MAX_RADPS), OMEGA_MAX_RADPS), abs=EPS)


def test_wheel_limit_keeps_turning_radius_at_steady_state() -> None:
    lim = MotionLimiter.from_config(VEHICLE)
    out = run(lim, V_MAX_MPS, OMEGA_MAX_RADPS, 2000)
    assert out.wheel_scale < 1.0
    assert max(abs(out.left_radps), abs(out.right_radps)) == pytest.approx(WHEEL_MAX_RADPS)
    assert out.v_mps / out.omega_radps == pytest.approx(V_MAX_MPS / OMEGA_MAX_RADPS)


target = st.one_of(
    st.floats(-3.0, 3.0),
    st.sampled_from([0.0, V_MAX_MPS, -V_BACK_MAX_MPS, OMEGA_MAX_RADPS, -OMEGA_MAX_RADPS,
                     math.nan, math.inf, -math.inf]),
)
tick_input = st.tuples(target, target, st.booleans(), st.integers(1, 200))  # v, ω, emergency, n


@pytest.mark.parametrize("vehicle", [VEHICLE, STIFF], ids=["qolo", "stiff"])
@given(seq=st.lists(tick_input, min_size=1, max_size=25))
def test_bounds_hold_between_consecutive_ticks(vehicle, seq) -> None:
    lim = MotionLimiter.from_config(vehicle)
    a = vehicle.limits.a_max_mps2 * DT_S
    al = vehicle.limits.alpha_max_radps2 * DT_S
    a_em = vehicle.limits.a_emergency_mps2 * DT_S
    al_em = vehicle.limits.alpha_emergency_radps2 * DT_S
    wmax = vehicle.geometry.wheel_max_radps
    v0 = w0 = 0.0
    for v_t, w_t, emergency, n in seq:
        for _ in range(n):
            out = lim.step(v_t, w_t, emergency=emergency)
            dv, dw = (a_em, al_em) if emergency else (a, al)
            assert abs(out.v_mps - v0) <= dv + EPS
            assert abs(out.omega_radps - w0) <= dw + EPS
            assert -V_BACK_MAX_MPS - EPS <= out.v_mps <= V_MAX_MPS + EPS
            assert abs(out.omega_radps) <= OMEGA_MAX_RADPS + EPS
            assert max(abs(out.left_radps), abs(out.right_radps)) <= wmax
            left, right = wheel_speeds(out.v_mps, out.omega_radps, vehicle.geometry)
            # pytest.approx(abs=1e-9)'s tolerance, written out: approx at each of up to
            # 5,000 ticks an example was most of this property's CPU
            assert abs(left - out.left_radps) <= max(1e-6 * abs(out.left_radps), 1e-9)
            assert abs(right - out.right_radps) <= max(1e-6 * abs(out.right_radps), 1e-9)
            if emergency:  # never moves away from zero
                assert abs(out.v_mps) <= abs(v0) and abs(out.omega_radps) <= abs(w0)
            v0, w0 = out.v_mps, out.omega_radps


def drive_to(lim: MotionLimiter, v: float, w: float) -> tuple[float, float]:
    out = run(lim, v, w, 1500)
    return out.v_mps, out.omega_radps


@pytest.mark.parametrize("vehicle", [VEHICLE, STIFF], ids=["qolo", "stiff"])
@given(v=st.floats(-1.0, 2.0), w=st.floats(-1.5, 1.5), emergency=st.booleans())
def test_stop_within_v_over_a_plus_one_tick(vehicle, v: float, w: float, emergency: bool) -> None:
    lim = MotionLimiter.from_config(vehicle)
    v0, w0 = drive_to(lim, v, w)
    lims = vehicle.limits
    a = lims.a_emergency_mps2 if emergency else lims.a_max_mps2
    al = lims.alpha_emergency_radps2 if emergency else lims.alpha_max_radps2
    t_v = t_w = None
    for k in range(1, 2000):
        out = lim.step(0.0, 0.0, emergency=emergency)
        if t_v is None and out.v_mps == 0.0:
            t_v = k * DT_S
        if t_w is None and out.omega_radps == 0.0:
            t_w = k * DT_S
        if t_v is not None and t_w is not None:
            break
    assert t_v is not None and t_w is not None
    assert t_v <= abs(v0) / a + DT_S + 1e-9
    assert t_w <= abs(w0) / al + DT_S + 1e-9


@pytest.mark.parametrize("vehicle", [VEHICLE, STIFF], ids=["qolo", "stiff"])
@given(start=st.tuples(st.floats(-1.0, 2.0), st.floats(-1.5, 1.5)),
       goal=st.tuples(st.floats(-1.0, 2.0), st.floats(-1.5, 1.5)))
def test_converges_to_scaled_target_without_stalling(vehicle, start, goal) -> None:
    """Progress is guaranteed: at least one axis moves a full step each tick."""
    lim = MotionLimiter.from_config(vehicle)
    v0, w0 = drive_to(lim, *start)
    vt = min(max(goal[0], -V_BACK_MAX_MPS), V_MAX_MPS)
    wt = min(max(goal[1], -vehicle.limits.omega_max_radps), vehicle.limits.omega_max_radps)
    left, right = wheel_speeds(vt, wt, vehicle.geometry)
    s = min(1.0, vehicle.geometry.wheel_max_radps / max(abs(left), abs(right), 1e-300))
    vt, wt = vt * s, wt * s
    n = (math.ceil(abs(vt - v0) / (vehicle.limits.a_max_mps2 * DT_S))
         + math.ceil(abs(wt - w0) / (vehicle.limits.alpha_max_radps2 * DT_S)) + 2)
    out = run(lim, *goal, n)
    assert out.v_mps == pytest.approx(vt, abs=1e-9)
    assert out.omega_radps == pytest.approx(wt, abs=1e-9)
    if abs(out.omega_radps) > 1e-6 and abs(wt) > 1e-6:  # turning radius of the target kept
        assert out.v_mps / out.omega_radps == pytest.approx(vt / wt, rel=1e-6, abs=1e-9)


def test_stiff_vehicle_exercises_the_straight_line_step() -> None:
    """Full straight ahead, then full spin: per-axis steps would leave the wheel limit."""
    lim = MotionLimiter.from_config(STIFF)
    run(lim, V_MAX_MPS, 0.0, 1000)
    wmax = STIFF.geometry.wheel_max_radps
    prev = (lim.v_mps, lim.omega_radps)
    slowed = 0
    for _ in range(1000):
        out = lim.step(0.0, OMEGA_MAX_RADPS)
        assert abs(out.v_mps - prev[0]) <= A_MAX_MPS2 * DT_S + EPS
        assert abs(out.omega_radps - prev[1]) <= 40.0 * DT_S + EPS
        peak = max(abs(out.left_radps), abs(out.right_radps))
        assert peak <= wmax
        # ω short of its full step while not yet at target: the straight-line step was taken
        slowed += (abs(out.omega_radps - prev[1]) < 40.0 * DT_S * (1 - 1e-6)
                   and out.omega_radps < OMEGA_MAX_RADPS - 1e-9)
        prev = (out.v_mps, out.omega_radps)
    assert slowed > 10
    assert out.omega_radps == pytest.approx(OMEGA_MAX_RADPS) and out.v_mps == pytest.approx(0.0)


def test_reset_and_state() -> None:
    lim = MotionLimiter.from_config(VEHICLE)
    run(lim, 1.0, 0.5, 10)
    assert lim.v_mps > 0 and lim.omega_radps > 0
    lim.reset()
    assert (lim.v_mps, lim.omega_radps) == (0.0, 0.0)
    with pytest.raises(ValueError):
        MotionLimiter(VEHICLE.limits, VEHICLE.geometry, 0)


# A vehicle where the acceleration is high against the yaw-rate limit: leaving a spin
# for straight ahead, the per-axis step would leave the wheel limit and ω is the axis
# that binds the straight-line step (STIFF covers the case where v binds).
QUICK = VEHICLE.model_copy(update={
    "limits": VEHICLE.limits.model_copy(update={"a_max_mps2": 20.0, "a_emergency_mps2": 40.0}),
    "geometry": VEHICLE.geometry.model_copy(update={"motor_rpm_max": 900.0}),
})
# (v, ω, ticks driven towards it from rest): settled starts, and one caught mid-transit
# from which the wheel-scaled goal (1.5, 0.407...) lies a rounding step outside the wheel
# limit, so the straight-line step is taken with both axes already within one step
_STARTS = [(0.0, OMEGA_MAX_RADPS, 1500), (0.0, -OMEGA_MAX_RADPS, 1500), (V_MAX_MPS, 0.0, 1500),
           (-0.5, 0.9, 1500), (0.6, -0.4, 1500), (0.0, 0.0, 1), (-0.7, -1.178, 61)]
_GOALS = [(V_MAX_MPS, 0.0), (V_MAX_MPS, 0.4070211642877557), (0.0, OMEGA_MAX_RADPS),
          (-0.7, -1.0), (1.2, -1.178), (0.3, 0.2)]


def _scaled_target(vehicle, v: float, w: float) -> tuple[float, float]:
    left, right = wheel_speeds(v, w, vehicle.geometry)
    s = min(1.0, vehicle.geometry.wheel_max_radps / max(abs(left), abs(right), 1e-300))
    return v * s, w * s


@pytest.mark.parametrize("vehicle", [QUICK, STIFF], ids=["quick", "stiff"])
def test_straight_line_step_approaches_the_target_without_passing_it(vehicle) -> None:
    """Towards a fixed target each axis moves monotonically, never past the (wheel-scaled)
    target, within its rate and the wheel limit, and at least one axis takes its full
    step each tick until the target is reached."""
    a = vehicle.limits.a_max_mps2 * DT_S
    al = vehicle.limits.alpha_max_radps2 * DT_S
    wmax = vehicle.geometry.wheel_max_radps
    omega_bound = 0  # ticks where ω, not v, bound a shortened step (the test checks itself)
    for start in _STARTS:
        for goal in _GOALS:
            lim = MotionLimiter.from_config(vehicle)
            out = run(lim, start[0], start[1], start[2])
            v0, w0 = out.v_mps, out.omega_radps
            vt, wt = _scaled_target(vehicle, *goal)
            for _ in range(3000):
                out = lim.step(*goal)
                dv, dw = out.v_mps - v0, out.omega_radps - w0
                assert abs(dv) <= a + EPS and abs(dw) <= al + EPS
                assert max(abs(out.left_radps), abs(out.right_radps)) <= wmax
                assert (vt - out.v_mps) * (vt - v0) >= -EPS, (start, goal)       # v not past
                assert (wt - out.omega_radps) * (wt - w0) >= -EPS, (start, goal)  # ω not past
                assert abs(vt - out.v_mps) <= abs(vt - v0) + EPS
                assert abs(wt - out.omega_radps) <= abs(wt - w0) + EPS
                reached = (abs(out.v_mps - vt) <= 1e-9 and abs(out.omega_radps - wt) <= 1e-9)
                full = abs(abs(dv) - a) <= 1e-9 or abs(abs(dw) - al) <= 1e-9
                assert reached or full, (start, goal, out)
                omega_bound += abs(abs(dw) - al) <= 1e-9 and abs(dv) < a * (1 - 1e-6) and (
                    abs(vt - out.v_mps) > a)
                v0, w0 = out.v_mps, out.omega_radps
                if reached:
                    break
            assert reached, (start, goal)
    assert omega_bound > 10 or vehicle is STIFF  # on QUICK the ω-bound step is taken


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_target_is_a_stop(bad: float) -> None:
    lim = MotionLimiter.from_config(VEHICLE)
    assert run(lim, bad, bad, 5)[:2] == (0.0, 0.0)        # from rest: stays at rest
    run(lim, 1.0, 0.5, 400)
    out = run(lim, bad, 0.5, 400)                         # v target 0, ω as asked
    assert (out.v_mps, out.omega_radps) == (0.0, pytest.approx(0.5))
    out = run(lim, 1.0, bad, 400)
    assert (out.v_mps, out.omega_radps) == (pytest.approx(1.0), 0.0)


def test_any_positive_period_is_accepted_and_the_refusal_names_it() -> None:
    assert MotionLimiter(VEHICLE.limits, VEHICLE.geometry, 1).period_ns == 1
    with pytest.raises(ValueError, match="period_ns must be positive, got -5"):
        MotionLimiter(VEHICLE.limits, VEHICLE.geometry, -5)
