description: >-
  On two CiA 402 drives (qolo_cia402):
  Forward lean (COP between beta2 and beta3) drives straight ahead: v cruises at
  k1 * 0.6 * P_max = 1.125 m/s with omega = 0, and releasing the bar stops the
  vehicle (hold-to-run) and returns to READY.
vehicle: qolo_cia402
duration_s: 8
seed: 1
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
  - {t_s: 5.5, posture: neutral, ramp_s: 0.3}
expect:
  - {name: ready before the lean, check: state_at, t_s: 1.9, state: READY}
  - {name: cruises forward, check: bounds, signal: v_cmd_mps, min: 1.10, max: 1.15, from_s: 4, until_s: 5.5}
  - {name: straight (omega ~ 0), check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01}
  - {name: stops after release, check: reaches, signal: v_cmd_mps, value: 0, within_s: 1.5, from_s: 5.5}
  - {name: stopped at the end, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 7.5}
  - {name: ready again, check: state_at, t_s: 7.9, state: READY}
