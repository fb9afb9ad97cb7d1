description: >-
  On two CiA 402 drives (qolo_cia402):
  Turn left (COP between beta3 and beta4): forward speed and a positive
  (counter-clockwise) yaw rate together, so the path curves to the left (y grows).
vehicle: qolo_cia402
duration_s: 8
seed: 2
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: turn_left, ramp_s: 0.5}
  - {t_s: 6, posture: neutral, ramp_s: 0.3}
expect:
  - {name: moves forward, check: bounds, signal: v_cmd_mps, min: 0.40, max: 0.55, from_s: 4, until_s: 6}
  - {name: turns counter-clockwise, check: bounds, signal: omega_cmd_radps, min: 0.30, max: 0.45, from_s: 4, until_s: 6}
  - {name: never turns right, check: never, signal: omega_cmd_radps, op: "<", value: -0.001}
  - {name: path curves left, check: bounds, signal: y_m, min: 0.3, from_s: 6}
