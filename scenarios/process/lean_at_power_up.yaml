description: >-
  PROCESS MODE: interlock/lean_at_power_up, shortened. A rider leaning forward
  at power-up does not drive off: WAIT_NEUTRAL with zero command until neutral
  has been held neutral_hold_s (1 s, from 2.5 s), then READY, and the next lean
  drives.
vehicle: vehicles/qolo_process.yaml
duration_s: 6
seed: 30
input:
  - {t_s: 0, posture: forward}
  - {t_s: 2.5, posture: neutral, ramp_s: 0.2}
  - {t_s: 4.3, posture: forward, ramp_s: 0.3}
expect:
  - {name: leaning at power-up, check: bounds, signal: pressure, min: 1500, from_s: 0.1, until_s: 2.5}
  - {name: waits for neutral, check: state_at, t_s: 2.4, state: WAIT_NEUTRAL}
  - {name: no command while leaning, check: bounds, signal: v_cmd_mps, min: 0, max: 0, until_s: 3.6}
  - {name: no yaw while leaning, check: bounds, signal: omega_cmd_radps, min: 0, max: 0, until_s: 3.6}
  - {name: not ready before the hold, check: state_at, t_s: 3.4, state: WAIT_NEUTRAL}
  - {name: ready after the hold, check: state_at, t_s: 4.1, state: READY}
  - {name: then drives, check: bounds, signal: v_cmd_mps, min: 1.0, from_s: 5.5, until_s: 6}
