description: >-
  On two CiA 402 drives (qolo_cia402):
  Backward with both thumbs and the body relaxed: the thumbs set the reverse
  magnitude, v = -v_back_max * (mean - threshold) / (full - threshold): 60 %
  presses (2400 mV) give -0.252 m/s, full presses -0.7 m/s; releasing both
  thumbs mid-reverse stops the vehicle and it stays stopped.
vehicle: qolo_cia402
duration_s: 10
seed: 21
input:
  - {t_s: 0, posture: neutral}
thumbs:
  - {t_s: 2, until_s: 4.5, left: 0.6, right: 0.6}
  - {t_s: 4.5, until_s: 7, left: 1.0, right: 1.0}
expect:
  - {name: gate opens, check: reaches, signal: backward_gate, value: 1, within_s: 0.2, from_s: 2}
  - {name: partial thumbs, check: bounds, signal: v_cmd_mps, min: -0.26, max: -0.24, from_s: 3, until_s: 4.5}
  - {name: full thumbs, check: bounds, signal: v_cmd_mps, min: -0.7, max: -0.69, from_s: 5.5, until_s: 7}
  - {name: body relaxed all along, check: never, signal: intent_active, op: "==", value: 1}
  - {name: stops after release, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.6, from_s: 7}
  - {name: never reverses after the stop, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 7.6}
  - {name: gate closed after release, check: bounds, signal: backward_gate, max: 0, from_s: 7.01}
