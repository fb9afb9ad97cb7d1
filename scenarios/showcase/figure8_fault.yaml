description: >-
  The README picture: one lap of the figure-8 course (forward, a full left loop,
  a full right loop), then on the closing straight a sensor channel reads NaN:
  the controller latches the fault within its reaction bound and stops at the
  emergency deceleration, and stays stopped in FAULT. `scripts/screenshot`
  renders docs/trace.png from this run.
vehicle: qolo
duration_s: 48
seed: 8
course:   # the lap's figure-8 (m, plant frame), as in endurance/figure8_10min
  - {name: start, x_m: 0.0, y_m: 0.0}
  - {name: straight_end, x_m: 6.07, y_m: 0.0}
  - {name: left_loop_far, x_m: 6.79, y_m: 2.53}
  - {name: right_loop_far, x_m: 6.59, y_m: -2.58}
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, cop: 0.0, pressure: 0.6, ramp_s: 0.5}
  - {t_s: 8, posture: turn_left, ramp_s: 0.5}
  - {t_s: 25, posture: turn_right, ramp_s: 0.5}
  - {t_s: 42, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 44.5, kind: sensor_nan, channel: fsr2}
expect:
  - {name: drives forward, check: bounds, signal: v_cmd_mps, min: 1.0, from_s: 4, until_s: 7.9}
  - {name: loops left, check: bounds, signal: omega_cmd_radps, min: 0.3, from_s: 10, until_s: 24.9}
  - {name: loops right, check: bounds, signal: omega_cmd_radps, max: -0.3, from_s: 27, until_s: 41.9}
  - {name: no reverse, check: never, signal: v_cmd_mps, op: "<", value: 0}
  - {name: driving before the fault, check: state_at, t_s: 44.4, state: DRIVING}
  - {name: faulted, check: state_at, t_s: 45, state: FAULT}
  - {name: stopped, check: always, signal: v_cmd_mps, op: "==", value: 0, from_s: 46}
