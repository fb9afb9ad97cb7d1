description: >-
  NEGATIVE (must fail): a forward lean with an expectation that deliberately
  claims the vehicle spins (omega >= 0.3 rad/s, v ~ 0). The controller drives
  straight, so both expectations fail with their evidence (time, value,
  bound): proves that expect entries bite and a wrong claim cannot pass.
vehicle: qolo
duration_s: 6
seed: 70
expected_verdict: fail
expect_failures: ["WRONG spins", "WRONG no forward speed"]   # exactly these
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
expect:
  - {name: WRONG spins, check: bounds, signal: omega_cmd_radps, min: 0.3, from_s: 4, until_s: 6}
  - {name: WRONG no forward speed, check: bounds, signal: v_cmd_mps, max: 0.01, from_s: 4, until_s: 6}
