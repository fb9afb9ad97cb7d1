description: >-
  PROCESS MODE: backward/one_thumb, shortened. The left thumb pressed at
  standstill opens the backward gate; the body (0.3 P_max) sets the reverse,
  -k1 * 900 = -0.56 m/s; releasing the bar stops (hold-to-run), releasing the
  thumb closes the gate. Expectation windows are the in-process ones; times that
  depend on a sample reaching the controller allow the process vehicle file's
  delivery tolerance (4 ms) on top.
vehicle: vehicles/qolo_process.yaml
duration_s: 6
seed: 20
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2.1, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 4.2, posture: neutral, ramp_s: 0.2}
thumbs:
  - {t_s: 1.8, until_s: 5.3, left: 1.0}
expect:
  - {name: gate opens at standstill, check: reaches, signal: backward_gate, value: 1, within_s: 0.204, from_s: 1.8}
  - {name: body magnitude reverse, check: bounds, signal: v_cmd_mps, min: -0.58, max: -0.54, from_s: 3.3, until_s: 4.2}
  - {name: straight back, check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01}
  - {name: moves backward, check: bounds, signal: x_m, max: -0.5, from_s: 4.9}
  - {name: hold-to-run stops, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 5.0}
  - {name: gate closed after release, check: bounds, signal: backward_gate, max: 0, from_s: 5.4}
