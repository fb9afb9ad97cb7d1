description: >-
  CiA 402: a drive that boots in another mode of operation. The right drive is
  in profile position (6061h = 1) and ignores the controller's 6060h = 3 (it
  acknowledges the SDO write). The controller reads 6061h back before NMT start,
  refuses to enable a drive in a mode it did not set (drive_mode_mismatch:
  value 1, bound 3) and never sends it a PDO; the start-up fails at once and
  nothing moves, though the rider leans.
vehicle: qolo_cia402
duration_s: 3
seed: 52
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.0, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 0, kind: drive_wrong_mode, side: right, mode: 1}
expect:
  - {name: start-up failed within 0.1 s, check: state_at, t_s: 0.1, state: FAULT}
  - {name: never moves, check: bounds, signal: v_cmd_mps, min: 0, max: 0}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 0.1}
