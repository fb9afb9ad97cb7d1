description: >-
  The posture law on the 2-row matrix bar (qolo_matrix, 11 FSRs with two per end
  column): forward (v > 0, omega ~ 0), turn_right (omega < 0), spin_left
  (omega > 0, v ~ 0), configured by the vehicle file alone.
vehicle: qolo_matrix
duration_s: 14
seed: 11
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
  - {t_s: 4.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 7.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 9, posture: spin_left}
  - {t_s: 12, posture: neutral}
expect:
  - {name: forward v, check: bounds, signal: v_cmd_mps, min: 1.05, max: 1.2, from_s: 3.5, until_s: 4.5}
  - {name: forward omega, check: bounds, signal: omega_cmd_radps, min: -0.02, max: 0.02, from_s: 3.5, until_s: 4.5}
  - {name: turn_right omega, check: bounds, signal: omega_cmd_radps, max: -0.25, from_s: 6, until_s: 7.5}
  - {name: spin_left omega, check: bounds, signal: omega_cmd_radps, min: 0.6, from_s: 10, until_s: 12}
  - {name: spin_left v, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001, from_s: 10, until_s: 12}
  - {name: ready at the end, check: state_at, t_s: 14, state: READY}
