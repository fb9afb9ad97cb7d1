"""Property-based tests of the whole controller in simulated time (issue 3, "must show").

Every example runs the real :class:`~firmware_bridge.controller.Controller`, the
real ``OdriveCanSimple`` and two real ``SimulatedDrive`` on a python-can
``virtual`` bus (``hil.dut.rig.Rig``), fed by a :class:`~hil.scenario.replay_adc.ReplayAdc`
built from a random rider timeline (segments of pressure, COP and thumb
presses through the nominal rider's contact model, 1 kHz, ADC noise floor),
with at most one random fault (sensor NaN / out of range / saturated / stale,
drive silent / error / no feedback, CAN send failure, emergency stop) and
random reset requests.

Each example is checked against *all* the invariants below (``check_all``),
from a second, independent specification: the limits are restated here as
constants (docs/design.md, the reference vehicle and the vehicle file's safety section; the
first test asserts the vehicle file agrees), and the stimulus-side facts
(drive pressure, thumbs above threshold, neutral, released, fault present)
are computed from the raw arrays, not read from the controller.

Invariants and the bounds they use (T = one motion tick = 2 ms, T_i = one
intent period = 1/150 s):

* speed: ``v_cmd <= V_MAX``, ``v_cmd >= -V_BACK_MAX``, ``|ω_cmd| <= Ω_MAX``,
  ``|wheel_cmd| <= wheel_max``;
* acceleration between consecutive motion ticks: ``|Δv| <= A_MAX·T`` and
  ``|Δω| <= ALPHA_MAX·T``, or the emergency values on ticks in FAULT/ESTOP;
* backward gate: ``v_ref < 0`` only while the gate reports open, and only when
  a thumb has been above its threshold at every intent tick for the debounce
  time; the gate opens only at standstill; while it is closed a negative
  ``v_cmd`` never becomes more negative;
* hold-to-run: from the first intent tick t_k that sees a released bar (P <
  p_neutral, both thumbs at or below the threshold) the command is exactly
  zero after ``ceil(max(|v|/(A_MAX·T), |ω|/(ALPHA_MAX·T)))`` motion ticks (v, ω
  the command just before t_k), i.e. within ``|v|/a + T_i + T`` of the release
  instant, and stays zero while released;
* fault stop: from the first motion tick at or after a FAULT/ESTOP
  transition, with that tick's command (v, ω), zero after
  ``ceil(max(|v|/(A_EM·T), |ω|/(ALPHA_EM·T)))`` more ticks (within
  ``|v|/a_em + T`` of that tick), zero while latched, and both simulated drives
  IDLE within ``command_watchdog_s + 2T`` after that;
* fault detection: a bad ADC sample latches at the first intent tick that
  reads it (stale: the first whose newest sample is older than
  ``stale_sample_s``); drive silent / no feedback within
  ``feedback_timeout_s + 2T``; drive error within ``heartbeat_period_s + 2T``;
  CAN send failure and emergency stop at the injection tick (+ T);
* start interlock: after power-up and after every accepted reset nothing moves
  (command and, after power-up, the simulated wheels exactly zero; no READY
  or DRIVING) until P < p_neutral was seen at every intent tick for
  ``neutral_hold_s`` after the drives came up; then READY follows at once;
* latch: it rises only with a FAULT/ESTOP transition and falls only through a
  ``request_reset`` that returned True; a request is refused while the rider
  is not neutral, while a sensor fault is present or while the command is not
  yet zero, and accepted when all is clear.
"""


from __future__ import annotations

from hypothesis import example, given
from hypothesis import strategies as st

from firmware_bridge.states import ControllerState as S
from tests.support.controller_spec import (
    A_EMERGENCY_MPS2,
    A_MAX_MPS2,
    ADC_HZ,
    ADC_MAX,
    ADC_MIN,
    ADC_SATURATION,
    ALPHA_EMERGENCY_RADPS2,
    ALPHA_MAX_RADPS2,
    COMMAND_WATCHDOG_S,
    FEEDBACK_TIMEOUT_S,
    GEAR_RATIO,
    HEARTBEAT_PERIOD_S,
    INTENT_HZ,
    K1_MPS_PER_UNIT,
    MAX_PRESSURE_FRACTION,
    MAX_RATE_HZ,
    MOTION_HZ,
    MOTOR_RPM_MAX,
    NEUTRAL_HOLD_S,
    OMEGA_MAX_RADPS,
    P_NEUTRAL,
    PROFILE,
    STALE_SAMPLE_S,
    STANDSTILL_OMEGA_RADPS,
    STANDSTILL_V_MPS,
    THUMB_DEBOUNCE_S,
    THUMB_FULL_PRESS,
    THUMB_THRESHOLD,
    TRACK_M,
    V_BACK_MAX_MPS,
    V_MAX_MPS,
    VEHICLE,
    WHEEL_MAX_RADPS,
    WHEEL_RADIUS_M,
    Case,
    Fault,
    Segment,
    check_all,
    fault_reset_cases,
    riding_cases,
    run_case,
)
from tests.support.hypothesis_profiles import costly


def test_vehicle_file_agrees_with_the_restated_limits() -> None:
    v = VEHICLE
    lim, g, s, d = v.limits, v.geometry, v.safety, v.drive
    assert (lim.v_max_mps, lim.v_back_max_mps, lim.omega_max_radps) == (
        V_MAX_MPS, V_BACK_MAX_MPS, OMEGA_MAX_RADPS)
    assert (lim.a_max_mps2, lim.alpha_max_radps2) == (A_MAX_MPS2, ALPHA_MAX_RADPS2)
    assert (lim.a_emergency_mps2, lim.alpha_emergency_radps2) == (
        A_EMERGENCY_MPS2, ALPHA_EMERGENCY_RADPS2)
    assert (g.wheel_radius_m, g.track_m, g.gear_ratio, g.motor_rpm_max) == (
        WHEEL_RADIUS_M, TRACK_M, GEAR_RATIO, MOTOR_RPM_MAX)
    assert g.wheel_max_radps == WHEEL_MAX_RADPS
    assert (v.intent.p_neutral, v.intent.k1_mps_per_unit) == (P_NEUTRAL, K1_MPS_PER_UNIT)
    assert (v.intent.rate_hz, v.motion.rate_hz) == (INTENT_HZ, MOTION_HZ)
    # sample-driven: every sample at ADC_HZ is a step (the rate allows it)
    assert (v.intent.trigger, v.intent.max_rate_hz) == ("sample", MAX_RATE_HZ)
    assert ADC_HZ <= MAX_RATE_HZ
    assert (s.neutral_hold_s, s.stale_sample_s, s.thumb_press_threshold, s.thumb_full_press,
            s.thumb_debounce_s, s.standstill_v_mps, s.standstill_omega_radps) == (
        NEUTRAL_HOLD_S, STALE_SAMPLE_S, THUMB_THRESHOLD, THUMB_FULL_PRESS, THUMB_DEBOUNCE_S,
        STANDSTILL_V_MPS, STANDSTILL_OMEGA_RADPS)
    assert (v.adc.min_value, v.adc.max_value, v.adc.saturation_value) == (
        ADC_MIN, ADC_MAX, ADC_SATURATION)
    assert (d.heartbeat_period_s, d.feedback_timeout_s, d.command_watchdog_s) == (
        HEARTBEAT_PERIOD_S, FEEDBACK_TIMEOUT_S, COMMAND_WATCHDOG_S)
    # the nominal profile, so the test's own P = max of the FSR channels is the law's P
    assert all(z == 0.0 for z in PROFILE.zero_offset.values()) and set(PROFILE.alpha) == {1.0}
    assert all(len(c.channels) == 1 for c in VEHICLE.sensors.columns)

def test_the_sweep_is_wider_than_the_limits() -> None:
    """The test checks itself: the generated stimulus saturates every limit it tests."""
    assert K1_MPS_PER_UNIT * MAX_PRESSURE_FRACTION * PROFILE.p_max > V_MAX_MPS
    assert THUMB_FULL_PRESS * 1.0 > THUMB_THRESHOLD > THUMB_FULL_PRESS * 0.3
    assert MAX_PRESSURE_FRACTION * PROFILE.p_max < ADC_SATURATION  # no accidental fault

# -- the property -----------------------------------------------------------------------
# One @given test checks every invariant on every example (each example costs a whole
# simulated controller run: ~2 s of simulated time), so each property above is judged on
# every example: random riding from power-up, and early faults with random reset
# requests (a costly property: 100 examples in CI, 10,000 nightly).
@given(st.one_of(riding_cases(), fault_reset_cases()))
# found by CI: an estop latched, then cleared 4 ms later by an accepted reset request
@example(Case(segments=(Segment(dur_ms=1, pressure=0.0, cop=0.0, thumb_l=0.0, thumb_r=0.0),
                        Segment(dur_ms=1, pressure=0.0, cop=0.0, thumb_l=0.0, thumb_r=0.0)),
              duration_ms=1800, fault=Fault(kind="estop", t0_ms=246, t1_ms=None, side="left",
                                            channel=0),
              resets_ms=(10, 250), seed=0))
@costly()
def test_every_invariant_holds_for_random_riding_faults_and_resets(case: Case) -> None:
    check_all(run_case(case))

def test_examples_do_exercise_each_invariant() -> None:
    """Fixed cases that must reach the states the properties judge (non-vacuity)."""
    fwd = Segment(400, 1.0, 0.0, 0.0, 0.0)
    rev = [Segment(600, 0.0, 0.0, 0.0, 0.0), Segment(500, 0.0, 0.0, 1.0, 1.0)]
    case = Case((Segment(1200, 0.0, 0.0, 0.0, 0.0), fwd, *rev, Segment(200, 0, 0, 0, 0)),
                3000, None, (), 1)
    tr = run_case(case)
    check_all(tr)
    r = tr.rows
    assert r["v"].max() > 0.5 and r["v"].min() < -0.2 and r["gate"].max() == 1.0
    fault = Fault("sensor_nan", 1800, 1900, channel=2)
    case2 = Case((Segment(1200, 0.0, 0.0, 0.0, 0.0), Segment(500, 1.2, 0.1, 0, 0),
                  Segment(500, 0.0, 0, 0, 0)), 2400, fault, (1850, 2150, 2250), 2)
    tr2 = run_case(case2)
    check_all(tr2)
    assert [ok for _, ok, *_ in tr2.requests] == [False, True, True]
    assert tr2.rows["latched"][-1] == 0.0 and any(x.dst == S.FAULT for x in tr2.transitions)
