description: >-
  SocketCAN VM lane, process mode (tests/socketcan/test_vm_socketcan.py, hil bench --dut
  process): qolo-controller as its own process on vcan0 at the emulation vehicle's
  timing. Neutral until READY (the drives' start-up and the 1 s neutral hold, with
  room for the emulated loop), a full forward lean, release.
vehicle: qolo_vm
limits_scale: 0.25          # written for hil bench at its default scale
golden: none
duration_s: 9
input:
  - {t_s: 0.0, posture: neutral}
  - {t_s: 4.0, posture: forward, pressure: 0.9}
  - {t_s: 6.5, posture: neutral}
expect:
  - {name: ready before the lean, check: state_at, t_s: 3.9, state: READY}
  # the run must drive and latch nothing: a run starved into SENSOR_STALE in READY once
  # passed both other expectations without moving (CI, 2026-12-24); until 8 s: the end's
  # SIGTERM latches STOP_REQUESTED, and its status frame can be stamped before 9 s
  - {name: no fault before the end, check: never, signal: fault_latched, op: "==", value: 1,
     until_s: 8.0}
  - {name: drives on the lean, check: reaches, signal: v_cmd_mps, value: 0.375,
     tolerance: 0.3, within_s: 2.4, from_s: 4.0}
  - {name: stops after release, check: reaches, signal: v_cmd_mps, value: 0, within_s: 2.0,
     from_s: 6.5}
