description: >-
  CiA 402: an EMCY mid-run. Driving forward, the left drive sends an EMCY 2310h
  (continuous over-current) and enters Fault. The EMCY is read in the same
  motion tick: the drive is faulted at once (before its next TPDO says so), the
  controller latches the fault and makes the controlled stop.
vehicle: qolo_cia402
duration_s: 6
seed: 47
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: drive_emcy, side: left, emcy_code: 0x2310}
expect:
  - {name: no fault before the EMCY, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 4 ms, check: reaches, signal: fault_latched, value: 1, within_s: 0.004, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.5, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.45}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.004}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
