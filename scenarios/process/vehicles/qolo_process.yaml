# Vehicle file: every parameter of the controller, units in the key names.
name: qolo
# PROCESS MODE (qolo-controller as its own process, samples over the injection port, drives
# in another process on udp_multicast): the wall-clock delivery tolerances below are wider
# than the shipped qolo.yaml (stale sample 0.1 s, drive heartbeat/feedback timeouts); every
# check and every other parameter as shipped.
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
  stale_sample_s: 0.1         # wall-clock delivery over UDP on a shared machine (shipped: 0.02)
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
  heartbeat_timeout_s: 0.5   # wall-clock delivery between processes (shipped: 0.25)
  feedback_timeout_s: 0.2    # wall-clock delivery between processes (shipped: 0.05)
  startup_timeout_s: 2.0
  command_watchdog_s: 0.1     # drive-side: no Set_Input_Vel for this long -> idle
  heartbeat_period_s: 0.1
  encoder_period_s: 0.01
can:
  interface: virtual
  channel: qolo
  bitrate: 500000
  options: {}
status:
  period_ns: 20000000         # the controller's status frame (qolo_controller.dbc) every 20 ms
  event_min_gap_ns: 40000000  # and at once on a state / fault cause / gate change, at most every 40 ms
  bus_load_max: 0.35          # drives' cyclic traffic + status, worst-case stuffing
adc_driver:
  inject:
    address: "127.0.0.1:47111"  # qolo-controller --adc inject: UDP port on loopback (docs/inject.md)
  ads1256:                    # Waveshare High-Precision AD/DA board on a Raspberry Pi
    spi_bus: 0
    spi_device: 0
    spi_max_speed_hz: 1920000 # SCLK <= f_CLKIN / 4
    gpio_chip: /dev/gpiochip0
    drdy_line: 17             # BCM numbering (board: DRDY 17, RST 18, CS 22)
    cs_line: 22
    reset_line: 18
    clkin_hz: 7680000
    vref_mv: 2500.0           # full scale 2 * vref / pga = 5000 mV
    pga_gain: 1
    data_rate_sps: 30000      # 7 channels cycled in about 1.6 ms (datasheet Table 14)
    input_buffer: false       # the buffer limits inputs to AVDD - 2 V; the FSRs reach 5 V
    auto_calibration: true
    drdy_timeout_s: 0.005     # no DRDY within this: the sample is not published (goes stale)
    channels: {fsr1: 0, fsr2: 1, fsr3: 2, fsr4: 3, fsr5: 4, thumb_left: 5, thumb_right: 6}
