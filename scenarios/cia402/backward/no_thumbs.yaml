description: >-
  On two CiA 402 drives (qolo_cia402):
  Reverse attempts without a valid thumb press must not reverse: a light press
  (30 %, below thumb_press_threshold) held while leaning, then a full tap of
  30 ms (shorter than the 50 ms debounce) at standstill followed by a lean.
  The gate never opens, v_ref and v_cmd are never negative, and the lean drives
  forward as usual.
vehicle: qolo_cia402
duration_s: 10
seed: 22
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2.2, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 4.5, posture: neutral, ramp_s: 0.2}
  - {t_s: 6.6, posture: forward, ramp_s: 0.3}
  - {t_s: 9, posture: neutral}
thumbs:
  - {t_s: 2, until_s: 5, left: 0.3, right: 0.3}
  - {t_s: 6.5, until_s: 6.53, left: 1.0}
expect:
  - {name: gate never opens, check: never, signal: backward_gate, op: "==", value: 1}
  - {name: no negative reference, check: never, signal: v_ref_mps, op: "<", value: 0}
  - {name: no negative command, check: never, signal: v_cmd_mps, op: "<", value: 0}
  - {name: light press leans forward, check: bounds, signal: v_cmd_mps, min: 0.5, from_s: 3.5, until_s: 4.5}
  - {name: tap then lean goes forward, check: bounds, signal: v_cmd_mps, min: 1.0, from_s: 8, until_s: 9}
  - {name: never moves backward, check: bounds, signal: x_m, min: -0.001}
