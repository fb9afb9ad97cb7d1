description: >-
  PROCESS MODE: the controller's process is frozen (SIGSTOP) at 3.5 s while
  driving forward at 1.1 m/s and resumed (SIGCONT) at 6 s. Nothing of the
  controller runs while frozen: the drives (simulated in the bench) must go IDLE
  by their own command watchdog (drive.command_watchdog_s, 0.1 s) and the wheels
  coast to standstill; on resume the program has lost time and must latch
  controller_stalled (motion.stall_s) rather than carry on with stale state - the
  check dut.freeze, judged from the bus.
vehicle: vehicles/qolo_process.yaml
duration_s: 7
seed: 52
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 3.5, until_s: 6.0, kind: dut_freeze}
expect:
  - {name: ready before the lean, check: state_at, t_s: 1.4, state: READY}
  - {name: driving when frozen, check: bounds, signal: v_cmd_mps, min: 1.0, max: 1.15, from_s: 3.0, until_s: 3.45}
