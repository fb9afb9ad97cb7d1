description: >-
  The same posture law on the 8-FSR row (qolo_row8), from its vehicle file alone:
  forward (v > 0, omega ~ 0), turn_left (omega > 0), spin_right (omega < 0, v ~ 0).
vehicle: qolo_row8
duration_s: 14
seed: 10
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
  - {t_s: 4.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 7.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 9, posture: spin_right}
  - {t_s: 12, posture: neutral}
expect:
  - {name: forward v, check: bounds, signal: v_cmd_mps, min: 1.05, max: 1.2, from_s: 3.5, until_s: 4.5}
  - {name: forward omega, check: bounds, signal: omega_cmd_radps, min: -0.02, max: 0.02, from_s: 3.5, until_s: 4.5}
  - {name: turn_left omega, check: bounds, signal: omega_cmd_radps, min: 0.25, from_s: 6, until_s: 7.5}
  - {name: spin_right omega, check: bounds, signal: omega_cmd_radps, max: -0.6, from_s: 10, until_s: 12}
  - {name: spin_right v, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001, from_s: 10, until_s: 12}
  - {name: ready at the end, check: state_at, t_s: 14, state: READY}
