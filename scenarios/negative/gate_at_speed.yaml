description: >-
  NEGATIVE (must fail): backward/thumb_at_speed's first half on a doctored
  vehicle file (vehicles/qolo_standstill_2mps.yaml) where "standstill" is any
  speed below 2 m/s. A thumb pressed at 1.1 m/s then opens the backward gate
  and the forward lean becomes a reverse command; the expectations that the
  gate stays closed and the vehicle never reverses fail. Proves the gate
  expectations catch a vehicle file that defeats the standstill condition
  (the always-on gate checks accept it: the gate is open, as configured).
vehicle: vehicles/qolo_standstill_2mps.yaml
duration_s: 8
seed: 72
expected_verdict: fail
expect_failures: ["gate stays closed when pressed at speed", "never reverses"]   # exactly these
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.3}
  - {t_s: 7, posture: neutral, ramp_s: 0.2}
thumbs:
  - {t_s: 4, until_s: 7.5, left: 1.0}
expect:
  - {name: gate stays closed when pressed at speed, check: never, signal: backward_gate, op: "==", value: 1}
  - {name: never reverses, check: never, signal: v_cmd_mps, op: "<", value: 0}
