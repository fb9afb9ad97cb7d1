description: >-
  Rider p7 (84 kg, BMI 25.9) drives forward, turns both ways and spins both ways with
  the vehicle's nominal profile (no calibration): the body's gain and bias make
  speeds and yaw rates differ from the nominal rider's, but every posture still
  gives the right sign pattern (forward: v > 0, omega ~ 0; turns: v > 0 with
  omega of the turn's sign; spins: v ~ 0), and releasing the bar stops.
vehicle: qolo
duration_s: 20
seed: 107
rider: p7
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
  - {t_s: 5.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 8.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 11.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 13, posture: spin_left}
  - {t_s: 15, posture: neutral}
  - {t_s: 16, posture: spin_right}
  - {t_s: 18, posture: neutral}
expect:
  - {name: forward v, check: bounds, signal: v_cmd_mps, min: 0.9, max: 1.45, from_s: 4, until_s: 5.5}
  - {name: forward omega, check: bounds, signal: omega_cmd_radps, min: -0.02, max: 0.02, from_s: 4, until_s: 5.5}
  - {name: turn_left omega, check: bounds, signal: omega_cmd_radps, min: 0.08, from_s: 7, until_s: 8.5}
  - {name: turn_left v, check: bounds, signal: v_cmd_mps, min: 0.3, from_s: 7, until_s: 8.5}
  - {name: turn_right omega, check: bounds, signal: omega_cmd_radps, max: -0.08, from_s: 10, until_s: 11.5}
  - {name: turn_right v, check: bounds, signal: v_cmd_mps, min: 0.3, from_s: 10, until_s: 11.5}
  - {name: spin_left omega, check: bounds, signal: omega_cmd_radps, min: 0.5, from_s: 14, until_s: 15}
  - {name: spin_left v, check: bounds, signal: v_cmd_mps, min: -0.03, max: 0.03, from_s: 14, until_s: 15}
  - {name: spin_right omega, check: bounds, signal: omega_cmd_radps, max: -0.5, from_s: 17, until_s: 18}
  - {name: spin_right v, check: bounds, signal: v_cmd_mps, min: -0.03, max: 0.03, from_s: 17, until_s: 18}
  - {name: stopped at the end, check: state_at, t_s: 20, state: READY}
  - {name: no fault, check: never, signal: fault_latched, op: "==", value: 1}
