description: >-
  Ten-minute endurance drive on a figure-8 course: ten laps, each forward at a
  different lean (0.5 to 0.7 P_max), a full left loop, a full right loop, a
  straight, spins both ways and a pause; the sixth lap's pause holds a short
  one-thumb reverse. Over 300,000 motion ticks the vehicle never faults, never
  exceeds a limit, never reverses outside the thumb press, sends every drive
  its command each tick (always-on cycle check) and ends READY.
vehicle: qolo
duration_s: 600
seed: 60
course:   # the first lap's figure-8 (m, plant frame); later laps shift along the drift
  - {name: start, x_m: 0.0, y_m: 0.0}
  - {name: straight_end, x_m: 6.07, y_m: 0.0}
  - {name: left_loop_far, x_m: 6.79, y_m: 2.53}
  - {name: right_loop_far, x_m: 6.59, y_m: -2.58}
  - {name: lap1_end, x_m: 13.06, y_m: -0.02}
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 2, cop: 0.0, pressure: 0.6, ramp_s: 0.5}
  - {t_s: 8, posture: turn_left, ramp_s: 0.5}
  - {t_s: 25, posture: turn_right, ramp_s: 0.5}
  - {t_s: 42, posture: forward, ramp_s: 0.5}
  - {t_s: 48, posture: spin_left, ramp_s: 0.3}
  - {t_s: 52, posture: spin_right, ramp_s: 0.3}
  - {t_s: 56, posture: neutral, ramp_s: 0.3}
  - {t_s: 61.5, cop: 0.0, pressure: 0.55, ramp_s: 0.5}
  - {t_s: 67.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 84.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 101.5, posture: forward, ramp_s: 0.5}
  - {t_s: 107.5, posture: spin_left, ramp_s: 0.3}
  - {t_s: 111.5, posture: spin_right, ramp_s: 0.3}
  - {t_s: 115.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 121, cop: 0.0, pressure: 0.65, ramp_s: 0.5}
  - {t_s: 127, posture: turn_left, ramp_s: 0.5}
  - {t_s: 144, posture: turn_right, ramp_s: 0.5}
  - {t_s: 161, posture: forward, ramp_s: 0.5}
  - {t_s: 167, posture: spin_left, ramp_s: 0.3}
  - {t_s: 171, posture: spin_right, ramp_s: 0.3}
  - {t_s: 175, posture: neutral, ramp_s: 0.3}
  - {t_s: 180.5, cop: 0.0, pressure: 0.5, ramp_s: 0.5}
  - {t_s: 186.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 203.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 220.5, posture: forward, ramp_s: 0.5}
  - {t_s: 226.5, posture: spin_left, ramp_s: 0.3}
  - {t_s: 230.5, posture: spin_right, ramp_s: 0.3}
  - {t_s: 234.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 240, cop: 0.0, pressure: 0.6, ramp_s: 0.5}
  - {t_s: 246, posture: turn_left, ramp_s: 0.5}
  - {t_s: 263, posture: turn_right, ramp_s: 0.5}
  - {t_s: 280, posture: forward, ramp_s: 0.5}
  - {t_s: 286, posture: spin_left, ramp_s: 0.3}
  - {t_s: 290, posture: spin_right, ramp_s: 0.3}
  - {t_s: 294, posture: neutral, ramp_s: 0.3}
  - {t_s: 299.5, cop: 0.0, pressure: 0.7, ramp_s: 0.5}
  - {t_s: 305.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 322.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 339.5, posture: forward, ramp_s: 0.5}
  - {t_s: 345.5, posture: spin_left, ramp_s: 0.3}
  - {t_s: 349.5, posture: spin_right, ramp_s: 0.3}
  - {t_s: 353.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 355.2, cop: 0.0, pressure: 0.3, ramp_s: 0.3}
  - {t_s: 357.2, posture: neutral, ramp_s: 0.2}
  - {t_s: 359, cop: 0.0, pressure: 0.6, ramp_s: 0.5}
  - {t_s: 365, posture: turn_left, ramp_s: 0.5}
  - {t_s: 382, posture: turn_right, ramp_s: 0.5}
  - {t_s: 399, posture: forward, ramp_s: 0.5}
  - {t_s: 405, posture: spin_left, ramp_s: 0.3}
  - {t_s: 409, posture: spin_right, ramp_s: 0.3}
  - {t_s: 413, posture: neutral, ramp_s: 0.3}
  - {t_s: 418.5, cop: 0.0, pressure: 0.55, ramp_s: 0.5}
  - {t_s: 424.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 441.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 458.5, posture: forward, ramp_s: 0.5}
  - {t_s: 464.5, posture: spin_left, ramp_s: 0.3}
  - {t_s: 468.5, posture: spin_right, ramp_s: 0.3}
  - {t_s: 472.5, posture: neutral, ramp_s: 0.3}
  - {t_s: 478, cop: 0.0, pressure: 0.65, ramp_s: 0.5}
  - {t_s: 484, posture: turn_left, ramp_s: 0.5}
  - {t_s: 501, posture: turn_right, ramp_s: 0.5}
  - {t_s: 518, posture: forward, ramp_s: 0.5}
  - {t_s: 524, posture: spin_left, ramp_s: 0.3}
  - {t_s: 528, posture: spin_right, ramp_s: 0.3}
  - {t_s: 532, posture: neutral, ramp_s: 0.3}
  - {t_s: 537.5, cop: 0.0, pressure: 0.6, ramp_s: 0.5}
  - {t_s: 543.5, posture: turn_left, ramp_s: 0.5}
  - {t_s: 560.5, posture: turn_right, ramp_s: 0.5}
  - {t_s: 577.5, posture: forward, ramp_s: 0.5}
  - {t_s: 583.5, posture: spin_left, ramp_s: 0.3}
  - {t_s: 587.5, posture: spin_right, ramp_s: 0.3}
  - {t_s: 591.5, posture: neutral, ramp_s: 0.3}
thumbs:
  - {t_s: 354.9, until_s: 357.7, left: 1.0}
expect:
  - {name: no fault in ten minutes, check: never, signal: fault_latched, op: "==", value: 1}
  - {name: never above v_max, check: bounds, signal: v_cmd_mps, max: 1.5}
  - {name: no reverse before the thumb press, check: never, signal: v_cmd_mps, op: "<", value: 0, until_s: 354.8}
  - {name: the one-thumb reverse, check: reaches, signal: v_cmd_mps, value: -0.5625, tolerance: 0.02, within_s: 2, from_s: 355.5}
  - {name: no reverse after the thumb press, check: never, signal: v_cmd_mps, op: "<", value: 0, from_s: 358.3}
  - {name: driving in the last lap, check: state_at, t_s: 560, state: DRIVING}
  - {name: ready at the end, check: state_at, t_s: 600, state: READY}
