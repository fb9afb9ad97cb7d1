description: >-
  On two CiA 402 drives (qolo_cia402):
  Spin right (COP below beta1): turns on the spot clockwise, omega = -0.74 rad/s
  with v = 0; the mirror of spin_left.
vehicle: qolo_cia402
duration_s: 7
seed: 5
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: spin_right}
  - {t_s: 5, posture: neutral}
expect:
  - {name: spins clockwise, check: bounds, signal: omega_cmd_radps, min: -0.78, max: -0.70, from_s: 3, until_s: 5}
  - {name: no forward speed, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001}
  - {name: stays on the spot, check: bounds, signal: x_m, min: -0.01, max: 0.01}
  - {name: heading falls, check: bounds, signal: heading_rad, max: -1.5, from_s: 5.5}
