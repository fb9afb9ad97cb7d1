description: >-
  PROCESS MODE: faults/sensor_out_of_range on the 5-FSR bar, shortened. fsr2
  reads 10 % above the ADC range while driving at 1.1 m/s (sensor_nan cannot be
  sent: the injection port drops non-finite datagrams): the fault latches at the
  next intent tick, the vehicle stops at a_emergency and the fault stays latched. Reaction windows
  are the in-process ones plus the process vehicle file's delivery tolerance (4 ms).
vehicle: vehicles/qolo_process.yaml
duration_s: 5
seed: 41
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 3.5, kind: sensor_out_of_range, channel: fsr2}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.498}
  - {name: latched within 0.024 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.024, from_s: 3.5}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.454, from_s: 3.5}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.0}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 3.53}
  - {name: in FAULT at the end, check: state_at, t_s: 5, state: FAULT}
