description: >-
  NEGATIVE (must fail): interlock/lean_at_power_up on a doctored vehicle file
  (vehicles/qolo_hold_0p1s.yaml) whose start-interlock hold is 0.1 s instead
  of 1 s. The controller is READY 0.1 s after the rider relaxes, and the
  expectation "still WAIT_NEUTRAL at 4.9 s" fails: proves the interlock timing
  is pinned by the suite, not just "eventually READY".
vehicle: vehicles/qolo_hold_0p1s.yaml
duration_s: 7
seed: 73
expected_verdict: fail
expect_failures: ["not ready before a 1 s hold"]   # exactly these
input:
  - {t_s: 0, posture: forward}
  - {t_s: 4, posture: neutral, ramp_s: 0.2}
expect:
  - {name: no command while leaning, check: bounds, signal: v_cmd_mps, min: 0, max: 0}
  - {name: not ready before a 1 s hold, check: state_at, t_s: 4.9, state: WAIT_NEUTRAL}
