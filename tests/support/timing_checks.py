"""The checks a test reports but does not require: they judge the host's timing (a loop's
jitter, a tick's spread on the bus, how soon a sample reaches the wheels), which on a
loaded, shared machine is not what the test is about. Every other check must pass."""

from __future__ import annotations

#: process mode (the program as its own process, judged from the bus)
PROCESS_TIMING = frozenset({"cycle.jitter", "cycle.send_spread", "latency.sample_to_command"})
#: the bench's own loop (in-process controller; the bench's loop statistics)
BENCH_LOOP_TIMING = frozenset({"cycle.jitter", "bench.loop.overruns",
                               "bench.loop.sample_to_frame", "latency.sample_to_command"})

__all__ = ["BENCH_LOOP_TIMING", "PROCESS_TIMING"]
