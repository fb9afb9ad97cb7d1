description: >-
  On two CiA 402 drives (qolo_cia402):
  sensor_stuck: from 4 s the centre sensor fsr3 holds its value (a frozen FSR).
  After safety.stuck_s = 2 s of an exactly constant reading the health stage
  latches a fault (not before: a live sensor always shows noise), the
  command ramps to zero at the emergency decelerations and the fault stays latched.
vehicle: qolo_cia402
duration_s: 8
seed: 40
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: sensor_stuck, channel: fsr3}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 5.9}
  - {name: latched within 2.1 s, check: reaches, signal: fault_latched, value: 1, within_s: 2.1, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 2.6, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 6.65}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 6.11}
  - {name: in FAULT at the end, check: state_at, t_s: 8, state: FAULT}
