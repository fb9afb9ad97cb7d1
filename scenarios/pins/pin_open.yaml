description: >-
  PINS (hil run --dut process --stimulus dac scenarios/pins): fsr2's input is cut from its buffer at 3.5 s while driving at 1.1 m/s; the wiring's pull-up takes it to the 5 V rail (10 ms time constant), the program latches sensor_saturated when it passes adc.saturation_value and stops.
  The program runs --adc ads1256 through the emulated DAC, analog path and ADS1256
  (docs/hil-wiring.md); pins.stop.pin_open checks the typed cause it latches.
vehicle: ../process/vehicles/qolo_process.yaml
duration_s: 5
seed: 61
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 3.5, kind: pin_open, channel: fsr2}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.498}
  - {name: latched within 0.1 s, check: reaches, signal: fault_latched, value: 1, within_s: 0.1, from_s: 3.5}
  - {name: controlled stop, check: reaches, signal: v_cmd_mps, value: 0, within_s: 0.6, from_s: 3.5}
  - {name: stays stopped, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 4.3}
  - {name: in FAULT at the end, check: state_at, t_s: 4.9, state: FAULT}
