# Vehicle file: every parameter of the controller, units in the key names.
name: qolo_vm
description: >-
  EMULATION timing for the SocketCAN VM lane (scripts/vm-socketcan): python-can on vcan
  under qemu software emulation costs 0.5-5 ms a frame (~100x native), so this is qolo.yaml
  with slower loops, slower encoder feedback and wider watchdog and staleness bounds (each
  marked "emulation"); everything else is qolo.yaml. Never for a real vehicle.
nominal_profile: qolo_vm_nominal.yaml
channels: [fsr1, fsr2, fsr3, fsr4, fsr5, thumb_left, thumb_right]   # ADC channel order
sensors:
  # +x towards the robot's left, origin at the bar centre
  columns:
    - {x_m: -0.0980, channels: [fsr1]}
    - {x_m: -0.0490, channels: [fsr2]}
    - {x_m: 0.0000, channels: [fsr3]}
    - {x_m: 0.0490, channels: [fsr4]}
    - {x_m: 0.0980, channels: [fsr5]}
  thumbs: {left: thumb_left, right: thumb_right}
adc:
  units: mV
  min_value: 0.0
  max_value: 5000.0
  saturation_value: 4990.0
  resolution_bits: 24
intent:
  rate_hz: 50                 # emulation (qolo: 150)
  p_neutral: 700.0            # calibrated pressure units (mV); below: v = w = 0
  k1_mps_per_unit: 0.000625   # v_m = min(k1 * P, v_max): saturates at P = 2400
  k2_radps_per_unit: 0.000491 # w_m = min(k2 * P, w_max): saturates at P = 2400
  trigger: sample             # the intent step runs on each ADC sample (fixed_rate: at rate_hz ticks)
  max_rate_hz: 50             # emulation (qolo: 200): at most the motion rate
  sample_to_command_s: 1.0    # emulation (qolo: 0.0025): the guest stalls ~0.5 s on a busy host
motion:
  rate_hz: 50                 # emulation (qolo: 500): ~140 frames/s on the bus in all
  wall_spin_ns: 0             # emulation (qolo: 200 us): no busy-wait; the guest runs 3 real-time processes
  stall_s: 1.0                # emulation (qolo: 0.05): the guest stalls ~0.5 s on a busy host
limits:
  v_max_mps: 1.5
  v_back_max_mps: 0.7
  omega_max_radps: 1.178      # 4.124 / 3.5 (public Qolo code)
  a_max_mps2: 1.5
  alpha_max_radps2: 4.5
  a_emergency_mps2: 3.0
  alpha_emergency_radps2: 9.0
geometry:
  wheel_radius_m: 0.152
  track_m: 0.548
  gear_ratio: 12.64
  motor_rpm_max: 1200.0
safety:
  neutral_hold_s: 1.0         # start interlock: neutral held this long before READY
  stale_sample_s: 2.5         # emulation (qolo: 0.02): the guest stalls ~0.5 s on a busy host, and starved the bench's sender 1.04 s once (CI, 2026-12-24)
  first_sample_timeout_s: 1.0 # started before samples flow: wait this long from power-up for the first
  stuck_s: 2.0                # a channel reading exactly the same for this long is stuck
  stuck_tolerance: 0.0        # ADC units; |change| <= this counts as "no change"
  thumb_press_threshold: 1500.0  # ADC units after offset; above: pressed
  thumb_full_press: 4000.0    # ADC units after offset; both thumbs at this: full reverse
  thumb_debounce_s: 0.05
  standstill_v_mps: 0.05      # backward gate opens only below these
  standstill_omega_radps: 0.1
calibration:
  p_max: 3000.0               # alpha_i = p_max / mean(top fraction of column pressure)
  top_fraction: 0.1
  segments: 10
  min_segment_s: 3.0
  min_neutral_s: 2.0
  min_beta_spacing: 0.05
  min_posture_separation: 0.05
  min_press_adc: 200.0        # a column whose top mean is below this is "flat"
  segment_keep_fraction: 0.6  # the middle part of each sweep segment used for a posture's COP
  min_active_fraction: 0.5    # fewer kept samples with P >= p_neutral: the posture is missing
drive:
  protocol: odrive_can_simple
  firmware: "0.6"            # ODrive firmware generation: "0.5" or "0.6" (docs/drives.md)
  node_ids: {left: 0, right: 1}
  wheel_signs: {left: 1, right: -1}
  heartbeat_timeout_s: 3.0    # emulation (qolo: 0.25)
  feedback_timeout_s: 1.5     # emulation (qolo: 0.05)
  startup_timeout_s: 30.0     # emulation (qolo: 2.0)
  command_watchdog_s: 2.0     # emulation (qolo: 0.1); drive-side: no Set_Input_Vel for this long -> idle
  heartbeat_period_s: 0.1
  encoder_period_s: 0.1       # emulation (qolo: 0.01)
can:
  interface: virtual           # hil run (simulated time); the VM lane gives --interface socketcan
  channel: qolo
  bitrate: 500000
  options: {}
recorder:
  # the writer is a Python process of its own at SCHED_OTHER, below the program and the drive
  # simulator (SCHED_FIFO): its start-up took 8.6 s in a quiet guest and more than 21 s on a
  # loaded host, where it served only after the run's end, and the bench killed the program
  # waiting 10 s for it to close its file (CI, 2026-12-24)
  start_timeout_s: 120.0      # emulation (qolo: 10)
  close_timeout_s: 60.0       # emulation (qolo: 10)
