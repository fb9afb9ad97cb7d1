description: >-
  PROCESS MODE: the controller's process is killed (SIGKILL) at 3.5 s while
  driving forward at 1.1 m/s. Nothing of the controller runs any more: the
  drives (simulated in the bench) must stop by their own command watchdog
  (drive.command_watchdog_s, 0.1 s) - the check dut.drive_watchdog - and
  report.json says that the controller died, and when (metrics.dut).
vehicle: vehicles/qolo_process.yaml
duration_s: 5
seed: 50
dut_kill_s: 3.5
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
expect:
  - {name: ready before the lean, check: state_at, t_s: 1.4, state: READY}
  - {name: driving when killed, check: bounds, signal: v_cmd_mps, min: 1.0, max: 1.15, from_s: 3.0, until_s: 3.45}
