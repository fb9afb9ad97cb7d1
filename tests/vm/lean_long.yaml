description: >-
  SocketCAN VM lane: a forward lean held to the end; a drive fault (a drive
  process killed, or frames dropped by the kernel) is injected by the test
  while driving, and the controller must make its safe stop.
vehicle: qolo_vm
duration_s: 14
input:
  - {t_s: 0.0, posture: neutral}
  - {t_s: 1.5, posture: forward, pressure: 0.9}
