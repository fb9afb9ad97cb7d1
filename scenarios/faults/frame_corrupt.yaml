description: >-
  frame_corrupt: 30 % of the drives' frames are corrupted for 6 s, half with random
  bytes and half with a wrong length. A wrong length or a non-finite value is counted,
  never trusted; a heartbeat of random bytes carries a non-zero error word, which
  latches a drive error, and the controller stops. When is the draw's: about 3 such
  heartbeats a second (two drives at 10 Hz, 15 % of them random), so the latch comes
  within 5 s of the injection in all but about e^-15 (3e-7) of draws. Here (seed 48) it
  latches on the first heartbeat; in process mode, where the draw follows the wall
  clock, it latched 0.32 s and 0.81 s after the injection in two runs.
vehicle: qolo
duration_s: 12
seed: 48
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.5, posture: forward, ramp_s: 0.5}
faults:
  - {t_s: 4, until_s: 10, kind: frame_corrupt, fraction: 0.3}
expect:
  - {name: no fault before the injection, check: never, signal: fault_latched, op: "==", value: 1, until_s: 3.998}
  - {name: latched within 5 s, check: reaches, signal: fault_latched, value: 1, within_s: 5, from_s: 4}
  - {name: stopped once latched, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 9.75}
  - {name: latched to the end, check: bounds, signal: fault_latched, min: 1, from_s: 9.01}
  - {name: in FAULT at the end, check: state_at, t_s: 12, state: FAULT}
