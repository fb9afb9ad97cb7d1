description: >-
  On two CiA 402 drives (qolo_cia402):
  frame_loss: 50 % of the frames to and from both drives are lost for 1 s.
  Feedback gaps soon exceed feedback_timeout_s, the watchdog latches a fault
  and the controller stops; the latch outlasts the lossy second.
vehicle: qolo_cia402
duration_s: 6
seed: 47
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, until_s: 5, kind: frame_loss, fraction: 0.5}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.5 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.5, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.95, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 5.0}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.51}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
