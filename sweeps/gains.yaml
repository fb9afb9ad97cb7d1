description: >-
  the speed gain and the acceleration limit against the shipped vehicle's
  invariants: forward and backward, two riders, 2 x 2 vehicle cells (8 cells).
  A lower a_max makes the stop after a release slower than the shipped vehicle
  allows, so forward's stop.release fails in those cells (judge: base); a lower
  k1 misses the scenarios' speed expectations. The sweep exits 1: that is its answer
scenarios: [../scenarios/postures/forward.yaml, ../scenarios/backward/one_thumb.yaml]
riders: [nominal, p1]
vehicle:
  intent.k1_mps_per_unit: [0.0005, 0.000625]
  limits.a_max_mps2: [1.0, 1.5]
judge: base
