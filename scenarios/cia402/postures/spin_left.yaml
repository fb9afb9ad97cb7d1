description: >-
  On two CiA 402 drives (qolo_cia402):
  Spin left (COP beyond beta4): turns on the spot counter-clockwise, omega =
  k2 * 0.5 * P_max = 0.74 rad/s with v = 0, so the position stays put while the
  heading grows.
vehicle: qolo_cia402
duration_s: 7
seed: 4
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: spin_left}
  - {t_s: 5, posture: neutral}
expect:
  - {name: spins counter-clockwise, check: bounds, signal: omega_cmd_radps, min: 0.70, max: 0.78, from_s: 3, until_s: 5}
  - {name: no forward speed, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001}
  - {name: stays on the spot, check: bounds, signal: x_m, min: -0.01, max: 0.01}
  - {name: heading grows, check: bounds, signal: heading_rad, min: 1.5, from_s: 5.5}
