description: >-
  On two CiA 402 drives (qolo_cia402):
  Explicit COP and pressure instead of named postures: the speed follows the
  pressure (v = k1 * P) while the COP stays in the forward band, a pressure below
  p_neutral (0.2 * P_max = 600 < 700) is the dead zone (v = 0, state back to
  READY), and a COP ramped from the centre to the left end moves the command
  from pure forward to pure spin.
vehicle: qolo_cia402
duration_s: 16
seed: 8
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, cop: 0.0, pressure: 0.4, ramp_s: 0.5}
  - {t_s: 4, cop: 0.0, pressure: 0.7, ramp_s: 0.5}
  - {t_s: 7, cop: 0.0, pressure: 0.2, ramp_s: 0.5}
  - {t_s: 9.5, cop: 0.0, pressure: 0.5, ramp_s: 0.5}
  - {t_s: 12, cop: 0.9, pressure: 0.5, ramp_s: 2}
  - {t_s: 15, posture: neutral}
expect:
  - {name: 0.4 P_max gives 0.75 m/s, check: bounds, signal: v_cmd_mps, min: 0.72, max: 0.78, from_s: 3, until_s: 4}
  - {name: 0.7 P_max gives 1.31 m/s, check: bounds, signal: v_cmd_mps, min: 1.28, max: 1.34, from_s: 6, until_s: 7}
  - {name: dead zone stops, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 9, until_s: 9.5}
  - {name: dead zone is READY, check: state_at, t_s: 9.4, state: READY}
  - {name: pressure column in the dead zone, check: bounds, signal: pressure, max: 700, from_s: 8, until_s: 9.5}
  - {name: centre COP is straight, check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01, from_s: 1.5, until_s: 12}
  - {name: left end spins, check: bounds, signal: omega_cmd_radps, min: 0.7, from_s: 14.5, until_s: 15}
  - {name: left end has no v, check: bounds, signal: v_cmd_mps, max: 0.001, from_s: 14.5, until_s: 15}
