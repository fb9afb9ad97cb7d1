description: >-
  On two CiA 402 drives (qolo_cia402):
  The thumb released mid-reverse while the body still leans: the gate closes at
  once and the reverse command ramps to zero at a_max (0.56 m/s in 0.38 s); it
  never keeps reversing. With the gate closed the same lean is a forward
  command again, so the vehicle then drives forward (v_ref = max(v_intent, 0)).
vehicle: qolo_cia402
duration_s: 9
seed: 23
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2.3, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 7.5, posture: neutral, ramp_s: 0.2}
thumbs:
  - {t_s: 2, until_s: 5, right: 1.0}
expect:
  - {name: reversing before the release, check: bounds, signal: v_cmd_mps, max: -0.5, from_s: 4, until_s: 5}
  - {name: gate closes on release, check: bounds, signal: backward_gate, max: 0, from_s: 5.01}
  - {name: reference not negative after release, check: bounds, signal: v_ref_mps, min: 0, from_s: 5.01}
  - {name: reverse ends within v/a_max, check: reaches, signal: v_cmd_mps, value: 0, tolerance: 0.003, within_s: 0.42, from_s: 5}
  - {name: never reverses again, check: never, signal: v_cmd_mps, op: "<", value: -0.000001, from_s: 5.45}
  - {name: lean drives forward again, check: bounds, signal: v_cmd_mps, min: 0.5, from_s: 6.5, until_s: 7.5}
