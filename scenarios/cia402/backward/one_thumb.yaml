description: >-
  On two CiA 402 drives (qolo_cia402):
  Backward with one thumb: the left thumb pad pressed at standstill opens the
  backward gate; the body then sets the reverse magnitude (0.3 P_max gives
  -k1 * 900 = -0.56 m/s, 0.6 P_max would give 1.125 m/s and is capped at
  v_back_max = 0.7 m/s); releasing the bar stops (hold-to-run) and releasing
  the thumb closes the gate.
vehicle: qolo_cia402
duration_s: 10
seed: 20
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2.3, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 4.5, cop: 0.0, pressure: 0.6, ramp_s: 0.3}
  - {t_s: 6.5, posture: neutral, ramp_s: 0.2}
thumbs:
  - {t_s: 2, until_s: 8, left: 1.0}
expect:
  - {name: gate opens at standstill, check: reaches, signal: backward_gate, value: 1, within_s: 0.2, from_s: 2}
  - {name: body magnitude reverse, check: bounds, signal: v_cmd_mps, min: -0.58, max: -0.54, from_s: 3.5, until_s: 4.5}
  - {name: capped at v_back_max, check: bounds, signal: v_cmd_mps, min: -0.7, max: -0.69, from_s: 5.5, until_s: 6.5}
  - {name: straight back, check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01}
  - {name: moves backward, check: bounds, signal: x_m, max: -1.0, from_s: 7}
  - {name: hold-to-run stops, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 7.5}
  - {name: gate closed after release, check: bounds, signal: backward_gate, max: 0, from_s: 8.01}
