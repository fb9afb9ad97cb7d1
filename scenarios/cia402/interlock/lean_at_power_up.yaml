description: >-
  On two CiA 402 drives (qolo_cia402):
  Start interlock: a rider already leaning forward on the bar at power-up does
  not drive off. The controller waits in WAIT_NEUTRAL with zero command until
  the rider has been neutral for neutral_hold_s (1 s, from 4 s), only then is
  READY, and the next lean drives normally.
vehicle: qolo_cia402
duration_s: 9
seed: 30
input:
  - {t_s: 0, posture: forward}
  - {t_s: 4, posture: neutral, ramp_s: 0.2}
  - {t_s: 6, posture: forward, ramp_s: 0.3}
expect:
  - {name: leaning at power-up, check: bounds, signal: pressure, min: 1500, from_s: 0.1, until_s: 4}
  - {name: waits for neutral, check: state_at, t_s: 3.9, state: WAIT_NEUTRAL}
  - {name: no command while leaning, check: bounds, signal: v_cmd_mps, min: 0, max: 0, until_s: 5.1}
  - {name: no yaw while leaning, check: bounds, signal: omega_cmd_radps, min: 0, max: 0, until_s: 5.1}
  - {name: not ready before the hold, check: state_at, t_s: 4.9, state: WAIT_NEUTRAL}
  - {name: ready after the hold, check: state_at, t_s: 5.5, state: READY}
  - {name: then drives, check: bounds, signal: v_cmd_mps, min: 1.0, from_s: 8, until_s: 9}
