description: >-
  On two CiA 402 drives (qolo_cia402):
  Light frame loss is tolerated: 5 % of the frames to and from both drives are
  lost for 4 s. No feedback gap reaches feedback_timeout_s, so no fault latches,
  the drive keeps cruising at 1.125 m/s and the always-on cycle check still sees
  one command per drive per tick (the loss is on the drives' side).
vehicle: qolo_cia402
duration_s: 8
seed: 50
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
  - {t_s: 7, posture: neutral, ramp_s: 0.2}
faults:
  - {t_s: 3, until_s: 7, kind: frame_loss, fraction: 0.05}
expect:
  - {name: no fault, check: never, signal: fault_latched, op: "==", value: 1}
  - {name: keeps cruising, check: bounds, signal: v_cmd_mps, min: 1.1, max: 1.15, from_s: 3, until_s: 7}
  - {name: still driving, check: state_at, t_s: 6.9, state: DRIVING}
