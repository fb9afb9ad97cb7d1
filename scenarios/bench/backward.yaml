description: >-
  BENCH (limits x0.25): the left thumb pressed at standstill opens the backward
  gate; the body's reverse (0.3 P_max asks -0.56 m/s) is capped at the bench's
  v_back_max (0.25 x 0.7 = 0.175 m/s); releasing the bar stops (hold-to-run) and
  releasing the thumb closes the gate.
vehicle: qolo
limits_scale: 0.25
duration_s: 8
seed: 20
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2.3, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 5, posture: neutral, ramp_s: 0.2}
thumbs:
  - {t_s: 2, until_s: 6.5, left: 1.0}
expect:
  - {name: gate opens at standstill, check: reaches, signal: backward_gate, value: 1, within_s: 0.2, from_s: 2}
  - {name: capped at the bench's v_back_max, check: bounds, signal: v_cmd_mps, min: -0.175, max: -0.17, from_s: 4, until_s: 5}
  - {name: straight back, check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01}
  - {name: hold-to-run stops, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 6}
  - {name: gate closed after release, check: bounds, signal: backward_gate, max: 0, from_s: 6.6}
