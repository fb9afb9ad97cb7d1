description: >-
  On two CiA 402 drives (qolo_cia402):
  sensor_nan: fsr2 reads NaN for 0.2 s while driving at 1.1 m/s. The fault
  latches on the first intent tick that sees it, the vehicle stops at a_emergency
  (1.1 m/s in 0.38 s), and the fault stays latched after the sensor recovers
  (no reset is asked for).
vehicle: qolo_cia402
duration_s: 6
seed: 41
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, until_s: 4.2, kind: sensor_nan, channel: fsr2}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.02 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.02, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.45, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.5}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.03}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
