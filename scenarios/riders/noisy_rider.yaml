description: >-
  A noisy rider (the nominal body with 60 mV of contact and tremor noise per
  sample, six times the noisiest named rider): forward still drives at about
  1.125 m/s and stays straight on average, the relaxed posture stays below
  p_neutral (no creeping), the acceleration limits smooth the noise, and noise
  is never mistaken for a stuck or out-of-range sensor.
vehicle: qolo
duration_s: 12
seed: 12
rider:
  weight_kg: 70.0
  height_m: 1.784
  bmi: 22.0
  xiphisternum_m: 0.19
  asymmetry: 0.0
  noise_std_adc: 60.0
  baseline_adc: 0.0
  gain: 1.0
  curvature: 0.0
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
  - {t_s: 6, posture: turn_left, ramp_s: 0.5}
  - {t_s: 9, posture: neutral, ramp_s: 0.3}
expect:
  - {name: forward despite noise, check: bounds, signal: v_cmd_mps, min: 1.0, max: 1.25, from_s: 4, until_s: 6}
  - {name: forward omega small, check: bounds, signal: omega_cmd_radps, min: -0.08, max: 0.08, from_s: 4, until_s: 6}
  - {name: turn_left omega, check: bounds, signal: omega_cmd_radps, min: 0.2, max: 0.55, from_s: 7.5, until_s: 9}
  - {name: no creeping at neutral (start), check: bounds, signal: v_cmd_mps, min: 0, max: 0, until_s: 1.9}
  - {name: no creeping at neutral (end), check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 10.5}
  - {name: noise is not a fault, check: never, signal: fault_latched, op: "==", value: 1}
