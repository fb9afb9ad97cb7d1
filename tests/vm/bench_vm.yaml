# Bench check bounds and timings for the SocketCAN VM lane (hil bench --bench-config), with the
# emulation vehicle qolo_vm: under qemu software emulation a frame costs 0.5-5 ms and
# the guest stalls for tens of ms (~0.5 s on a busy host); encoder feedback comes every 100 ms (qolo: 10 ms).
latency_max_s: 1.0             # default 0.15: one 100 ms encoder period plus emulation stalls
rate_tolerance_frac: 0.6       # default 0.25
tracking_max_out_fraction: 0.1 # default 0.02
max_overrun_fraction: 0.2      # default 0.01
fault_tail_s: 0.5              # default 0.2
stop_timeout_s: 5.0            # default 1.0
stop_confirm_timeout_s: 5.0    # default 0.5
jitter_bound_ns: 50000000      # default 0.5 ms: the motion task's p99 start jitter under emulation
observation:                   # hil bench --dut process (the program as its own process)
  delivery_tolerance_s: 0.1    # default 0.004: receive stamps and socket delivery in the guest
  send_spread_ns: 20000000     # default 0.5 ms: a tick's compute before its send varies by 20 ms
  program_start_timeout_s: 300.0  # default 30: Python starts in 20 s - 2.5 min under qemu
  program_stop_timeout_s: 30.0   # default 10: beyond the vehicle recorder.close_timeout_s; exit 0.7 s quiet, 4.3 s loaded
