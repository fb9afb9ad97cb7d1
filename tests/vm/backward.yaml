description: >-
  SocketCAN VM lane: the left thumb pressed at standstill opens the backward gate,
  the body sets the reverse magnitude (capped at the bench's scaled v_back_max),
  releasing the bar stops, releasing the thumb closes the gate.
vehicle: qolo_vm
limits_scale: 0.25          # written for hil bench at its default scale
duration_s: 6.5
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.8, cop: 0.0, pressure: 0.4, ramp_s: 0.3}
  - {t_s: 4.5, posture: neutral, ramp_s: 0.2}
thumbs:
  - {t_s: 1.5, until_s: 5.5, left: 1.0}
expect:
  - {name: gate opens at standstill, check: reaches, signal: backward_gate, value: 1, within_s: 0.5, from_s: 1.5}
  - {name: hold-to-run stops, check: bounds, signal: v_cmd_mps, min: 0, max: 0, from_s: 5.6}
  - {name: gate closed after release, check: bounds, signal: backward_gate, max: 0, from_s: 6.0}
