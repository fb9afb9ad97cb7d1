description: >-
  On two CiA 402 drives (qolo_cia402):
  rogue_sender: from 4 s another node on the bus (its own bus handle) sends an
  RPDO1 to the left drive (node 1, id 0x201: controlword 000Fh, 600 rpm) at
  100 Hz. The controller sees a frame on its own command id that it did not send:
  it latches can_foreign_command (the id, the data, the time) on the next motion
  tick and stops as for a drive fault.
vehicle: qolo_cia402
duration_s: 6
seed: 53
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, until_s: 4.5, kind: rogue_sender, rate_hz: 100, frames: [{id: 0x201, data: "0f00 58020000"}]}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 0.004 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.004, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.45, from_s: 4}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.004}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
