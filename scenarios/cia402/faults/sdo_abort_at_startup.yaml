description: >-
  CiA 402: an SDO abort during configuration. The right drive aborts the write
  of its mode of operation (6060h, abort code 06090030h: value range exceeded).
  The start-up fails at once as a named start-up failure (drive, object, abort
  code), not a traceback; the controller latches the fault and nothing moves.
vehicle: qolo_cia402
duration_s: 3
seed: 50
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.0, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 0, kind: drive_sdo_abort, side: right, index: 0x6060, abort_code: 0x06090030}
expect:
  - {name: start-up failed within 0.1 s, check: state_at, t_s: 0.1, state: FAULT}
  - {name: never moves, check: bounds, signal: v_cmd_mps, min: 0, max: 0}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 0.1}
