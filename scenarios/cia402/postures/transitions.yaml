description: >-
  On two CiA 402 drives (qolo_cia402):
  Every posture in one continuous ride, each blended into the next without
  passing through neutral: forward -> turn_left -> forward -> turn_right ->
  spin_right -> spin_left (omega reverses at alpha_max) -> forward -> neutral.
  Each window pins the sign pattern of (v, omega); the always-on checks prove the
  changes stay within the acceleration limits.
vehicle: qolo_cia402
duration_s: 24
seed: 7
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
  - {t_s: 4.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 7.5, posture: forward, ramp_s: 0.5}
  - {t_s: 10.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 13.5, posture: spin_right, ramp_s: 0.5}
  - {t_s: 16, posture: spin_left, ramp_s: 0.5}
  - {t_s: 19, posture: forward, ramp_s: 0.5}
  - {t_s: 22, posture: neutral, ramp_s: 0.3}
expect:
  - {name: forward v, check: bounds, signal: v_cmd_mps, min: 1.05, from_s: 3.5, until_s: 4.5}
  - {name: forward omega, check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01, from_s: 3.5, until_s: 4.5}
  - {name: turn_left omega, check: bounds, signal: omega_cmd_radps, min: 0.3, from_s: 6, until_s: 7.5}
  - {name: turn_left v, check: bounds, signal: v_cmd_mps, min: 0.4, max: 0.55, from_s: 6, until_s: 7.5}
  - {name: forward again, check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01, from_s: 9.5, until_s: 10.5}
  - {name: turn_right omega, check: bounds, signal: omega_cmd_radps, max: -0.3, from_s: 12, until_s: 13.5}
  - {name: spin_right on the spot, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001, from_s: 15, until_s: 16}
  - {name: spin_right omega, check: bounds, signal: omega_cmd_radps, max: -0.7, from_s: 15, until_s: 16}
  - {name: spin_left omega, check: bounds, signal: omega_cmd_radps, min: 0.7, from_s: 17.5, until_s: 19}
  - {name: spin_left on the spot, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001, from_s: 17.5, until_s: 19}
  - {name: final forward, check: bounds, signal: v_cmd_mps, min: 1.05, from_s: 21, until_s: 22}
  - {name: stopped at the end, check: state_at, t_s: 24, state: READY}
  - {name: never reverses, check: never, signal: v_cmd_mps, op: "<", value: -0.000001}
