description: >-
  The nominal closed-loop rider of closed_loop/figure8_torso with its turn-left
  and turn-right postures swapped in its calibration: wanting to turn left it
  leans into the right-turn band, the loop through the pose drives it further
  off, and the course check fails (gates not passed, lap not finished). Proves
  the loop is closed through the rider's model of its calibration.
vehicle: qolo
duration_s: 45
seed: 14
rider: {closed_loop: {body: nominal, control: {calibration: {swap_turns: true}}}}
course: figure8
expected_verdict: fail
expect_failures: [course.gates, course.lap_time]
