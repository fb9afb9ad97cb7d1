description: >-
  PROCESS MODE: faults/drive_error, shortened. The left drive (simulated in the
  bench) enters its error state (DC_BUS_UNDER_VOLTAGE, axis IDLE); its next
  heartbeat carries the error to the controller process, which latches a fault
  and stops. Windows are the in-process ones plus the delivery tolerance (4 ms).
vehicle: vehicles/qolo_process.yaml
duration_s: 5
seed: 45
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 3.5, kind: drive_error, side: left, code: DC_BUS_UNDER_VOLTAGE}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.498}
  - {name: latched within 0.114 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.114, from_s: 3.5}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.504, from_s: 3.5}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.05}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 3.62}
  - {name: in FAULT at the end, check: state_at, t_s: 5, state: FAULT}
