description: >-
  On two CiA 402 drives (qolo_cia402):
  A thumb held through power-up never opens the backward gate: the rider leans
  once READY with the thumb still held and goes forward, not backward. Only
  after releasing and pressing again at standstill does the gate open.
vehicle: qolo_cia402
duration_s: 10
seed: 31
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2.5, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 4.5, posture: neutral, ramp_s: 0.2}
  - {t_s: 7, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 9.5, posture: neutral}
thumbs:
  - {t_s: 0, until_s: 5.5, left: 1.0}
  - {t_s: 6.5, until_s: 9.8, left: 1.0}
expect:
  - {name: gate closed through the power-up press, check: bounds, signal: backward_gate, max: 0, until_s: 6.49}
  - {name: lean goes forward, check: bounds, signal: v_cmd_mps, min: 0.5, from_s: 3.5, until_s: 4.5}
  - {name: no reverse before the re-press, check: never, signal: v_cmd_mps, op: "<", value: 0, until_s: 6.5}
  - {name: re-press opens, check: reaches, signal: backward_gate, value: 1, within_s: 0.2, from_s: 6.5}
  - {name: reverses after the re-press, check: bounds, signal: v_cmd_mps, max: -0.5, from_s: 8.5, until_s: 9.5}
