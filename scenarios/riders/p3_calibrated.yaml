description: >-
  Rider p3 (55 kg, BMI 21.0, light and slightly right-biased) calibrated through the bench: Algorithm 1 on a replayed
  neutral recording and a ten-segment maximum-press sweep of this rider, then
  the same course as p3_nominal with the new profile. Calibration removes the
  rider's gain and bias, so speeds and yaw rates come close to the nominal
  rider's: forward 1.125 m/s, turn omega ~ 0.37 rad/s, spin omega ~ 0.74 rad/s.
vehicle: qolo
duration_s: 20
seed: 203
rider: p3
calibrate: {neutral_s: 2.5, sweep_segment_s: 3.5}
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
  - {t_s: 5.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 8.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 11.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 13, posture: spin_left}
  - {t_s: 15, posture: neutral}
  - {t_s: 16, posture: spin_right}
  - {t_s: 18, posture: neutral}
expect:
  - {name: forward v, check: bounds, signal: v_cmd_mps, min: 1.05, max: 1.2, from_s: 4, until_s: 5.5}
  - {name: forward omega, check: bounds, signal: omega_cmd_radps, min: -0.02, max: 0.02, from_s: 4, until_s: 5.5}
  - {name: turn_left omega, check: bounds, signal: omega_cmd_radps, min: 0.25, max: 0.5, from_s: 7, until_s: 8.5}
  - {name: turn_left v, check: bounds, signal: v_cmd_mps, min: 0.35, max: 0.6, from_s: 7, until_s: 8.5}
  - {name: turn_right omega, check: bounds, signal: omega_cmd_radps, min: -0.5, max: -0.25, from_s: 10, until_s: 11.5}
  - {name: turn_right v, check: bounds, signal: v_cmd_mps, min: 0.35, max: 0.6, from_s: 10, until_s: 11.5}
  - {name: spin_left omega, check: bounds, signal: omega_cmd_radps, min: 0.65, max: 0.82, from_s: 14, until_s: 15}
  - {name: spin_left v, check: bounds, signal: v_cmd_mps, min: -0.03, max: 0.03, from_s: 14, until_s: 15}
  - {name: spin_right omega, check: bounds, signal: omega_cmd_radps, min: -0.82, max: -0.65, from_s: 17, until_s: 18}
  - {name: spin_right v, check: bounds, signal: v_cmd_mps, min: -0.03, max: 0.03, from_s: 17, until_s: 18}
  - {name: stopped at the end, check: state_at, t_s: 20, state: READY}
  - {name: no fault, check: never, signal: fault_latched, op: "==", value: 1}
