description: >-
  BENCH (limits x0.25): a right-turn posture drives forward while turning
  clockwise; at the scaled limits v comes to about 0.19 m/s and omega to about
  0.15 rad/s (the limiter keeps the turn's curvature, about 0.8 rad/m, as at full
  limits); releasing stops.
vehicle: qolo
limits_scale: 0.25
duration_s: 8
seed: 3
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: turn_right, ramp_s: 0.5}
  - {t_s: 5.5, posture: neutral, ramp_s: 0.3}
expect:
  - {name: ready before the lean, check: state_at, t_s: 1.9, state: READY}
  - {name: moves forward, check: bounds, signal: v_cmd_mps, min: 0.17, max: 0.21, from_s: 4, until_s: 5.5}
  - {name: turns clockwise, check: bounds, signal: omega_cmd_radps, min: -0.17, max: -0.13, from_s: 4, until_s: 5.5}
  - {name: never turns left, check: never, signal: omega_cmd_radps, op: ">", value: 0.001}
  - {name: stopped at the end, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 7.5}
