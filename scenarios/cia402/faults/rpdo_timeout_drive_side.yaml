description: >-
  CiA 402: an RPDO timeout on the drive's side. Driving forward, the left drive
  stops receiving its RPDO1 (the controller keeps sending it: the loss is the
  drive's). After its RPDO deadline (1400h:05, drive.command_watchdog_s = 0.1 s)
  the drive sends EMCY 8250h (RPDO timeout, error register 11h: generic and
  communication) and enters Fault; the controller latches drive_emergency and
  stops.
vehicle: qolo_cia402
duration_s: 6
seed: 53
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: drive_rpdo_timeout, side: left}
expect:
  - {name: no fault before the deadline, check: never, signal: fault_latched, op: "==", value: 1, until_s: 4.098}
  - {name: latched within 0.11 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.11, from_s: 4}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.6, from_s: 4}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.6}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 4.11}
  - {name: in FAULT at the end, check: state_at, t_s: 6, state: FAULT}
