description: >-
  On two CiA 402 drives (qolo_cia402):
  A relaxed rider (neutral, only the ADC noise floor on the sensors) never moves:
  the controller boots, passes the start interlock to READY and stays there with
  zero command and no fault.
vehicle: qolo_cia402
duration_s: 5
seed: 6
input:
  - {t_s: 0, posture: neutral}
expect:
  - {name: waits for neutral first, check: state_at, t_s: 0.5, state: WAIT_NEUTRAL}
  - {name: ready after the hold, check: state_at, t_s: 1.5, state: READY}
  - {name: stays ready, check: always, signal: state, op: "!=", value: 3}
  - {name: never commands speed, check: bounds, signal: v_cmd_mps, min: 0, max: 0}
  - {name: never commands yaw, check: bounds, signal: omega_cmd_radps, min: 0, max: 0}
  - {name: no fault, check: never, signal: fault_latched, op: "==", value: 1}
