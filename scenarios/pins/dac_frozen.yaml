description: >-
  PINS (hil run --dut process --stimulus dac scenarios/pins): the DAC stops updating
  at 3 s while driving at 1.1 m/s; the rider releases the bar at 3.5 s, which the
  held outputs do not pass on. The program cannot tell held outputs from a still
  rider; the bench's stimulus watchdog sees the ADC read off what the DAC was set
  for (stimulus.watchdog_tolerance_mv for stimulus.watchdog_s) and stops the program
  (SIGTERM: its controlled stop, stop_requested); pins.stop.dac_frozen checks the
  cause (docs/hil-wiring.md).
vehicle: ../process/vehicles/qolo_process.yaml
duration_s: 5
seed: 65
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
  - {t_s: 3.5, posture: neutral, ramp_s: 0.3}
faults:
  - {t_s: 3.0, kind: dac_frozen}
expect:
  - {name: no fault before the freeze, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.5}
  - {name: latched after the release, check: reaches, signal: fault_latched, value: 1, within_s: 0.3, from_s: 3.5}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.9, from_s: 3.5}
