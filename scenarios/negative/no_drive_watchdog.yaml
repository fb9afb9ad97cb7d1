description: >-
  NEGATIVE (must fail): the CAN send failure of faults/can_send_failure on a
  doctored vehicle file (vehicles/qolo_no_drive_watchdog.yaml) whose drives'
  own command watchdog is 30 s instead of 0.1 s. The controller latches the
  fault and ramps its command to zero, but cannot reach the drives: they keep
  turning at the last command, and the measured-wheel expectation (wheels
  slow down within 1.5 s) fails. Proves that the drive-side watchdog is what
  stops a vehicle that lost its controller, and that the suite catches a drive
  configured without it (the always-on checks judge the command only). The
  latched fault must be the send failure and no other kind (cause:can_send_failed).
vehicle: vehicles/qolo_no_drive_watchdog.yaml
duration_s: 6
seed: 71
expected_verdict: fail
expect_failures: ["wheels slow down by the drive watchdog", "cause:can_send_failed"]   # exactly these
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, kind: can_send_failure}
expect:
  - {name: latched at once, check: reaches, signal: fault_latched, value: 1, within_s: 0.01, from_s: 4}
  - {name: wheels slow down by the drive watchdog, check: bounds, signal: wheel_left_meas_radps, min: -2.0, max: 2.0, from_s: 5.5}
