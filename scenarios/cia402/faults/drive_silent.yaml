description: >-
  On two CiA 402 drives (qolo_cia402):
  drive_silent: the right drive goes silent (no heartbeat, no feedback, ignores
  frames). The link watchdog latches a fault once its feedback is older than
  drive.feedback_timeout_s (50 ms) and the controller stops both wheels.
vehicle: qolo_cia402
duration_s: 6
seed: 44
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: drive_silent, side: right}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.06 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.06, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.5, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.55}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.07}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
