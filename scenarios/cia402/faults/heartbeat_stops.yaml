description: >-
  CiA 402: a heartbeat that stops. Driving forward, the right drive's heartbeat
  producer (1017h, 100 ms) stops while its TPDOs go on; the controller's
  heartbeat consumer misses it after drive.heartbeat_timeout_s (0.25 s),
  latches the fault and stops.
vehicle: qolo_cia402
duration_s: 6
seed: 48
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: drive_heartbeat_stop, side: right}
expect:
  - {name: no fault before the timeout, check: never, signal: fault_latched, op: "==", value: 1, until_s: 4.14}
  - {name: latched within 0.26 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.26, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.7, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.7}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
