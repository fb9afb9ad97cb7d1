# Nominal calibration profile (no rider measured): z = 0, alpha = 1.
vehicle: qolo_cia402
rider: nominal
created: '2026-12-13T00:00:00Z'
method: nominal
source: {}
zero_offset:
  fsr1: 0.0
  fsr2: 0.0
  fsr3: 0.0
  fsr4: 0.0
  fsr5: 0.0
  thumb_left: 0.0
  thumb_right: 0.0
alpha: [1.0, 1.0, 1.0, 1.0, 1.0]
beta: [-0.6, -0.2, 0.2, 0.6]
p_max: 3000.0
