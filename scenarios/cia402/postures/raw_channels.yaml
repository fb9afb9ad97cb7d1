description: >-
  On two CiA 402 drives (qolo_cia402):
  Raw channel values bypass the rider model: 1800 mV on the centre sensor fsr3
  alone (COP 0, P = 1800) drives straight at k1 * 1800 = 1.125 m/s; 1500 mV on
  the right-end sensor fsr1 alone (COP -1) spins clockwise at k2 * 1500 = 0.74
  rad/s. Each raw value is held for 1.8 s, less than safety.stuck_s (a channel
  reading exactly the same value for 2 s is a stuck sensor: faults/sensor_stuck).
vehicle: qolo_cia402
duration_s: 8
seed: 9
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, channels: {fsr3: 1800.0}}
  - {t_s: 3.3, posture: neutral}
  - {t_s: 5, channels: {fsr1: 1500.0}}
  - {t_s: 6.8, posture: neutral}
expect:
  - {name: centre sensor drives forward, check: bounds, signal: v_cmd_mps, min: 1.12, max: 1.13, from_s: 2.5, until_s: 3.3}
  - {name: centre sensor is straight, check: bounds, signal: omega_cmd_radps, min: -0.001, max: 0.001, from_s: 1.5, until_s: 4.5}
  - {name: recorded raw fsr3, check: bounds, signal: adc_fsr3, min: 1799, max: 1801, from_s: 1.6, until_s: 3.29}
  - {name: right-end sensor spins clockwise, check: bounds, signal: omega_cmd_radps, min: -0.74, max: -0.73, from_s: 5.5, until_s: 6.79}
  - {name: right-end sensor has no v, check: bounds, signal: v_cmd_mps, min: -0.001, max: 0.001, from_s: 5, until_s: 6.8}
  - {name: no stuck-sensor fault, check: never, signal: fault_latched, op: "==", value: 1}
