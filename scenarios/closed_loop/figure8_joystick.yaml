description: >-
  The same nominal closed-loop rider drives the figure-8 with the joystick
  (vehicle qolo_joystick): it deflects the stick through its own model of the
  joystick mapping. It passes every gate in order, hits no marker and finishes
  within the lap-time limit.
vehicle: qolo_joystick
duration_s: 45
seed: 14
rider: {closed_loop: {body: nominal}}
course: figure8
expect:
  - {name: no fault, check: never, signal: fault_latched, op: "==", value: 1}
  - {name: never reverses, check: never, signal: v_cmd_mps, op: "<", value: 0}
