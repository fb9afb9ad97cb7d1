description: >-
  BENCH (limits x0.25): pressing at the bar's left end spins on the spot
  counter-clockwise at the bench's omega_max (0.2945 rad/s) with no forward
  speed; the wheels turn in opposite directions.
vehicle: qolo
limits_scale: 0.25
duration_s: 7
seed: 4
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: spin_left}
  - {t_s: 5, posture: neutral}
expect:
  - {name: spins counter-clockwise, check: bounds, signal: omega_cmd_radps, min: 0.29, max: 0.2945, from_s: 3, until_s: 5}
  - {name: no forward speed, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001}
  - {name: the wheels turn apart, check: bounds, signal: wheel_left_meas_radps, max: -0.25, from_s: 3.5, until_s: 5}
  - {name: stopped at the end, check: bounds, signal: omega_cmd_radps, min: 0, max: 0, from_s: 6.5}
