description: >-
  A nominal closed-loop rider drives the paper's figure-8 (two markers 5 m apart)
  with the torso bar: it sees the pose each intent tick, follows the centreline
  by pure pursuit and leans through its own model of the intent law. It passes
  every gate in order, hits no marker and finishes within the lap-time limit.
vehicle: qolo
duration_s: 45
seed: 14
rider: {closed_loop: {body: nominal}}
course: figure8
expect:
  - {name: no fault, check: never, signal: fault_latched, op: "==", value: 1}
  - {name: never reverses, check: never, signal: v_cmd_mps, op: "<", value: 0}
