description: >-
  BENCH (limits x0.25): a rider leaning forward when the controller starts does
  not drive off: WAIT_NEUTRAL with zero command until neutral has been held
  neutral_hold_s (1 s, from 3 s), then READY, and the next lean drives.
vehicle: qolo
limits_scale: 0.25
duration_s: 7.5
seed: 30
input:
  - {t_s: 0, posture: forward}
  - {t_s: 3, posture: neutral, ramp_s: 0.2}
  - {t_s: 5, posture: forward, ramp_s: 0.3}
expect:
  - {name: waits for neutral, check: state_at, t_s: 2.9, state: WAIT_NEUTRAL}
  - {name: no command while leaning, check: bounds, signal: v_cmd_mps, min: 0, max: 0, until_s: 4.1}
  - {name: not ready before the hold, check: state_at, t_s: 3.9, state: WAIT_NEUTRAL}
  - {name: ready after the hold, check: state_at, t_s: 4.6, state: READY}
  - {name: then drives, check: bounds, signal: v_cmd_mps, min: 0.3, from_s: 6.8, until_s: 7.5}
