description: >-
  On two CiA 402 drives (qolo_cia402):
  can_send_failure: the controller's CAN sends fail from 4 s (a dead
  transceiver). The first failed Set_Input_Vel latches a fault; the command
  ramps to zero and, unable to reach them, the controller relies on the drives'
  own command watchdog: the measured wheel speeds decay (drive idle, coasting).
vehicle: qolo_cia402
duration_s: 6
seed: 49
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: can_send_failure}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.01 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.01, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.45, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.5}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.02}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
  - {name: wheels slow down by the drive watchdog, check: bounds, signal: wheel_left_meas_radps, min: -2.0, max: 2.0, from_s: 5.5}
