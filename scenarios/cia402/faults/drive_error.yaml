description: >-
  On two CiA 402 drives (qolo_cia402):
  drive_error: the left drive sends an EMCY (5000h, device hardware: a
  CiA 402 drive_error takes no ODrive code; drive_emcy names one) and enters
  Fault; the EMCY marks it faulted at once and the controller latches a fault
  and stops.
vehicle: qolo_cia402
duration_s: 6
seed: 45
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: drive_error, side: left}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.11 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.11, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.5, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.55}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.12}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
