description: >-
  PROCESS MODE (hil run --dut process): postures/forward, shortened, against
  qolo-controller as its own process. Neutral until READY, a forward lean from
  2 s cruises at k1 * 0.6 * P_max = 1.125 m/s with omega = 0, releasing the bar
  at 4.5 s stops the vehicle and returns to READY.
vehicle: vehicles/qolo_process.yaml
duration_s: 6
seed: 1
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, posture: forward, ramp_s: 0.5}
  - {t_s: 4.5, posture: neutral, ramp_s: 0.3}
expect:
  - {name: ready before the lean, check: state_at, t_s: 1.9, state: READY}
  - {name: cruises forward, check: bounds, signal: v_cmd_mps, min: 1.10, max: 1.15, from_s: 3.7, until_s: 4.5}
  - {name: straight (omega ~ 0), check: bounds, signal: omega_cmd_radps, min: -0.01, max: 0.01}
  - {name: stops after release, check: reaches, signal: v_cmd_mps, value: 0, within_s: 1.2, from_s: 4.5}
  - {name: ready again, check: state_at, t_s: 5.9, state: READY}
