description: >-
  On two CiA 402 drives (qolo_cia402):
  A thumb pressed while driving forward at 1.1 m/s keeps the gate closed, and
  keeps it closed after the vehicle stops while the thumb is still held (a press
  made at speed never opens the gate later); the lean meanwhile drives forward
  only. Released and pressed again at standstill, the thumb opens the gate and
  the lean reverses.
vehicle: qolo_cia402
duration_s: 15
seed: 24
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.3}
  - {t_s: 6.5, posture: neutral, ramp_s: 0.2}
  - {t_s: 8, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 9.5, posture: neutral, ramp_s: 0.2}
  - {t_s: 11.5, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 14, posture: neutral}
thumbs:
  - {t_s: 4, until_s: 10.5, left: 1.0}
  - {t_s: 11, until_s: 14.5, left: 1.0}
expect:
  - {name: at speed when pressed, check: bounds, signal: v_cmd_mps, min: 1.0, from_s: 3.5, until_s: 4.2}
  - {name: gate closed through the first press, check: bounds, signal: backward_gate, max: 0, until_s: 10.99}
  - {name: stopped with the thumb held, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 7.5, until_s: 8}
  - {name: lean with held thumb goes forward, check: bounds, signal: v_cmd_mps, min: 0.5, from_s: 9, until_s: 9.5}
  - {name: no reverse before the re-press, check: never, signal: v_cmd_mps, op: "<", value: 0, until_s: 11}
  - {name: re-press at standstill opens, check: reaches, signal: backward_gate, value: 1, within_s: 0.2, from_s: 11}
  - {name: then the lean reverses, check: bounds, signal: v_cmd_mps, min: -0.58, max: -0.54, from_s: 13, until_s: 14}
