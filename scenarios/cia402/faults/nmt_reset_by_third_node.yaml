description: >-
  CiA 402: NMT reset by a third node. Driving forward, another node on the bus
  sends the left drive NMT reset node (81h). The drive restarts as CiA 301 says:
  power stage off, every object back to its default, the boot-up message (701h,
  00h), Pre-operational, no PDO. The controller sees the NMT frame on its own
  NMT id, not sent by it, and latches can_foreign_command on arrival (the
  boot-up would also tell it the drive is no longer running: drive_not_running);
  it stops.
vehicle: qolo_cia402
duration_s: 6
seed: 51
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: drive_nmt_reset, side: left, command: reset_node}
expect:
  - {name: no fault before the reset, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 4 ms, check: reaches, signal: fault_latched, value: 1, within_s: 0.004, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.5, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.5}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.004}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
