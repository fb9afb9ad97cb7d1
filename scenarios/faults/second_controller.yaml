description: >-
  One controller per bus: from 4 s a second controller on the same bus (its own
  bus handle) sends its status frame (Qolo_Status, id 0x7E0: state DRIVING) every
  20 ms. The running controller latches can_second_controller (the id, the data,
  the time) on the next motion tick and stops as for a foreign command. (At
  start-up the program refuses to start instead: exit 3, docs/deploy.md.)
vehicle: qolo
duration_s: 6
seed: 61
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: rogue_sender, rate_hz: 50, frames: [{id: 0x7E0, data: "0300 0000 0000 0000"}]}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.004 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.004, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.45, from_s: 4}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.004}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
