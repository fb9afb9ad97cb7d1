# Vehicle file: every parameter of the controller, units in the key names.
name: qolo
# DOCTORED for a negative scenario (the drives' own command watchdog is effectively disabled); everything else as the shipped qolo.yaml
description: >-
  Qolo prototype (paper Fig. 3a): one row of 5 FSRs (44 x 44 mm, 5 mm apart) plus two thumb pads, ADS1256 ADC in mV; reference numbers from the public Qolo control code.
nominal_profile: qolo_nominal.yaml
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
  rate_hz: 150
  p_neutral: 700.0            # calibrated pressure units (mV); below: v = w = 0
  k1_mps_per_unit: 0.000625   # v_m = min(k1 * P, v_max): saturates at P = 2400
  k2_radps_per_unit: 0.000491 # w_m = min(k2 * P, w_max): saturates at P = 2400
  trigger: sample             # the intent step runs on each ADC sample (fixed_rate: at rate_hz ticks)
  max_rate_hz: 200            # a faster stream is rate-limited to this, by its sample times
  sample_to_command_s: 0.0025 # a sample's first command within this: one motion period + the step
motion:
  rate_hz: 500
  wall_spin_ns: 200000        # wall clock: sleep, then busy-wait this long before a deadline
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
  stale_sample_s: 0.02        # an ADC sample older than this is a fault (3 intent ticks)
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
  heartbeat_timeout_s: 0.25
  feedback_timeout_s: 0.05
  startup_timeout_s: 2.0
  command_watchdog_s: 30.0   # DOCTORED    # drive-side: no Set_Input_Vel for this long -> idle
  heartbeat_period_s: 0.1
  encoder_period_s: 0.01
can:
  interface: virtual
  channel: qolo
  bitrate: 500000
  options: {}
