description: >-
  On two CiA 402 drives (qolo_cia402):
  Turn right (COP between beta1 and beta2): forward speed with a negative
  (clockwise) yaw rate, the mirror of turn_left; the path curves right (y falls).
vehicle: qolo_cia402
duration_s: 8
seed: 3
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: turn_right, ramp_s: 0.5}
  - {t_s: 6, posture: neutral, ramp_s: 0.3}
expect:
  - {name: moves forward, check: bounds, signal: v_cmd_mps, min: 0.40, max: 0.55, from_s: 4, until_s: 6}
  - {name: turns clockwise, check: bounds, signal: omega_cmd_radps, min: -0.45, max: -0.30, from_s: 4, until_s: 6}
  - {name: never turns left, check: never, signal: omega_cmd_radps, op: ">", value: 0.001}
  - {name: path curves right, check: bounds, signal: y_m, max: -0.3, from_s: 6}
