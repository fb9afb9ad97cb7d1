description: >-
  CiA 402: a drive that stays in Switch on disabled (it ignores the Shutdown
  controlword, e.g. its enable input is open). The start-up does not come up:
  after drive.startup_timeout_s (2 s) it fails naming the left drive, the
  controller latches the fault and nothing ever moves, though the rider leans.
vehicle: qolo_cia402
duration_s: 4
seed: 49
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.0, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 0, kind: drive_stays_disabled, side: left}
expect:
  - {name: still starting before the timeout, check: state_at, t_s: 1.99, state: BOOT}
  - {name: start-up failed at the timeout, check: state_at, t_s: 2.01, state: FAULT}
  - {name: never moves, check: bounds, signal: v_cmd_mps, min: 0, max: 0}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 2.01}
