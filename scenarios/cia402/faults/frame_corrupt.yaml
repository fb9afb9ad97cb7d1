description: >-
  On two CiA 402 drives (qolo_cia402):
  frame_corrupt: 30 % of the drives' frames are corrupted for 1 s. Garbage is
  counted, never trusted: the missing valid feedback makes the watchdog latch a
  fault and the controller stops.
vehicle: qolo_cia402
duration_s: 6
seed: 48
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, until_s: 5, kind: frame_corrupt, fraction: 0.3}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.25 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.25, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.7, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.75}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.26}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
