description: >-
  BENCH (limits x0.25): while driving at the bench's v_max, fsr2 reads 10 % above
  the ADC range: the sensor fault latches at the next intent tick and the wheels
  stop at the vehicle's own emergency deceleration (kept at 3 m/s^2 by the
  scaling), then stay stopped with the fault latched.
vehicle: qolo
limits_scale: 0.25
duration_s: 6
seed: 42
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: sensor_out_of_range, channel: fsr2}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: driving at the injection, check: bounds, signal: v_cmd_mps, min: 0.37, from_s: 3.5, until_s: 3.99}
  - {name: latched within 0.02 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.02, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.2, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.3}
  - {name: in FAULT at the end, check: state_at, t_s: 5.9, state: FAULT}
