name: bench_drive_60s
description: >-
  Benchmark drive (bench/scenario_gen.py): 60 s laps of forward, turns, spins
  and a reverse with the left thumb; measures speed, proves nothing new.
vehicle: qolo
golden: none
duration_s: 60
seed: 8
rider: nominal
input:
  - {t_s: 0, posture: neutral, ramp_s: 0}
  - {t_s: 3, posture: forward, ramp_s: 0.5}
  - {t_s: 12, posture: turn_left, ramp_s: 0.5}
  - {t_s: 18, posture: forward, ramp_s: 0.5}
  - {t_s: 22, posture: turn_right, ramp_s: 0.5}
  - {t_s: 28, posture: neutral, ramp_s: 0.3}
  - {t_s: 31, posture: spin_left, ramp_s: 0.3}
  - {t_s: 36, posture: spin_right, ramp_s: 0.3}
  - {t_s: 41, posture: neutral, ramp_s: 0.3}
  - {t_s: 45, posture: forward, ramp_s: 0.5}
  - {t_s: 52, posture: neutral, ramp_s: 0.3}
  - {t_s: 55, posture: forward, ramp_s: 0.5}
thumbs:
  - {t_s: 44, until_s: 52.5, left: 1, right: 0}
