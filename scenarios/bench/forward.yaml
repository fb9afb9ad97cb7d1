description: >-
  BENCH (hil bench, limits x0.25, wheels lifted): a forward lean drives straight
  ahead at the bench's v_max (0.25 x 1.5 = 0.375 m/s: the body asks
  k1 * 0.6 * P_max = 1.125 m/s), ramping at the scaled a_max (0.375 m/s^2);
  releasing the bar stops the wheels (hold-to-run) and returns to READY.
vehicle: qolo
limits_scale: 0.25
duration_s: 8
seed: 1
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
  - {t_s: 5, posture: neutral, ramp_s: 0.3}
# max 0.3751: a capture rebuilds v_cmd from float32 wheel velocities (a few 1e-8 over)
expect:
  - {name: ready before the lean, check: state_at, t_s: 1.9, state: READY}
  - {name: cruises at the bench's v_max, check: bounds, signal: v_cmd_mps, min: 0.37, max: 0.3751, from_s: 3.8, until_s: 5}
  - {name: straight (omega ~ 0), check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01}
  - {name: the wheels follow, check: bounds, signal: wheel_left_meas_radps, min: 2.2, from_s: 4.2, until_s: 5}
  - {name: stops after release, check: reaches, signal: v_cmd_mps, value: 0, within_s: 1.6, from_s: 5}
  - {name: stopped at the end, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 7}
  - {name: ready again, check: state_at, t_s: 7.9, state: READY}
