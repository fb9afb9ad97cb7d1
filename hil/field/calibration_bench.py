"""``qolo-controller calibrate`` on the bench: the program as its own process, the two
drives simulated here, and a rider (:class:`~hil.riders.prompted.PromptedRider`) who
follows the prompts it reads from the bus and answers through the injection port.

:func:`calibrate_on_bench` runs one session end to end in wall-clock time on a
``udp_multicast`` bus of its own and returns what happened; it is the bench's proof
that the guided calibration works as a whole (tests/hil/field/test_calibration_bench.py).
"""

from __future__ import annotations

import contextlib
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firmware_bridge.adc.inject import encode_datagram
from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.prompt import CalStep
from firmware_bridge.config import CanConfig, load_profile, load_vehicle, nominal_profile_path
from hil.dut.process.setup import (
    DUT_RT_PRIORITY,
    RT_PRIORITY,
    UDP_PORTS,
    free_udp_port,
    fresh_group,
    realtime_priority,
)
from hil.riders.prompted import PromptedRider
from hil.sim.registry import make_sim_pair

NS_PER_S = 1_000_000_000


@dataclass
class CalibrationBenchResult:
    """One bench session: the program's exit code, the steps the rider saw, its log."""

    exit_code: int | None
    steps: list[CalStep] = field(default_factory=list)
    samples_sent: int = 0
    log: str = ""
    timed_out: bool = False


def calibrate_on_bench(vehicle_path: Path, out: Path, *, rider: str = "nominal",
                       seed: int = 0, record_dir: Path | None = None, timeout_s: float = 120.0,
                       interrupt_at: CalStep | None = None,
                       popen: Callable[..., subprocess.Popen[bytes]] = subprocess.Popen
                       ) -> CalibrationBenchResult:
    """Run ``qolo-controller calibrate --out out`` against the bench's drives and rider.

    Args:
        vehicle_path: the vehicle file the program and the simulated drives use.
        rider: the rider model (``nominal``, ``p1``..``p8``).
        record_dir: the program's flight recordings (None: not recorded).
        timeout_s: the whole session at most (s); then the program is stopped.
        interrupt_at: send SIGINT to the program when the rider first sees this step.
        popen: starts the program (``subprocess.Popen``'s signature; a test's own, which
            puts it in a process group of its own).
    """
    vehicle = load_vehicle(vehicle_path)
    believed = load_profile(nominal_profile_path(vehicle_path), vehicle)
    rng = np.random.default_rng(seed)
    rng_rider, rng_sim = rng.spawn(2)
    cfg = CanConfig(interface="udp_multicast", channel=fresh_group(),
                    bitrate=vehicle.can.bitrate,
                    options={"port": int(np.random.default_rng().integers(*UDP_PORTS))})
    port = free_udp_port()
    cmd = [sys.executable, "-m", "firmware_bridge", "calibrate", "--vehicle", str(vehicle_path),
           "--adc", "inject", "--adc-address", f"127.0.0.1:{port}", "--out", str(out),
           "--interface", cfg.interface, "--channel", str(cfg.channel),
           "--can-option", f"port={cfg.options['port']}", "--rt-priority",
           str(DUT_RT_PRIORITY), "--log-format", "json",
           *(["--record-dir", str(record_dir)] if record_dir is not None else ["--no-record"])]
    spy, sim_bus = open_bus(cfg), open_bus(cfg)
    sims = make_sim_pair(sim_bus, vehicle, rng=rng_sim, tick_rate_hz=vehicle.motion.rate_hz)
    person = PromptedRider(vehicle, believed, rider, rng_rider)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    res = CalibrationBenchResult(exit_code=None)
    proc: subprocess.Popen[bytes] | None = None
    period_ns = NS_PER_S // vehicle.motion.rate_hz
    sample_ns = NS_PER_S // vehicle.intent.rate_hz
    log_path = out.with_name(f".{out.name}.bench.log")
    try:
        with realtime_priority(RT_PRIORITY), log_path.open("wb") as log_file:
            proc = popen(cmd, stdout=subprocess.DEVNULL, stderr=log_file)
            mono0 = time.monotonic_ns()
            next_tick, next_sample, seq = mono0, mono0, 0
            deadline = mono0 + round(timeout_s * NS_PER_S)
            interrupted = False
            while proc.poll() is None:
                now = time.monotonic_ns()
                sims.tick(now - mono0)
                msg = spy.recv(0.0)
                while msg is not None:
                    person.on_frame(msg)
                    msg = spy.recv(0.0)
                if now >= next_sample:
                    tx.sendto(encode_datagram(seq, now, person.sample()), ("127.0.0.1", port))
                    seq += 1
                    next_sample += sample_ns
                    if next_sample < now:
                        next_sample = now + sample_ns
                if (interrupt_at is not None and not interrupted
                        and interrupt_at in person.steps):
                    interrupted = True
                    proc.send_signal(signal.SIGINT)
                if now > deadline:
                    res.timed_out = True
                    proc.send_signal(signal.SIGTERM)
                    deadline = now + 10 * NS_PER_S
                next_tick += period_ns
                delay = next_tick - time.monotonic_ns()
                if delay > 0:
                    time.sleep(delay / NS_PER_S)
                else:
                    next_tick = time.monotonic_ns()
            res.exit_code = proc.returncode
            res.samples_sent = seq
    finally:
        if proc is not None and proc.poll() is None:  # the bench failed: no program left
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        with contextlib.suppress(Exception):
            tx.close()
        for bus in (spy, sim_bus):
            with contextlib.suppress(Exception):
                bus.shutdown()
    res.steps = list(person.steps)
    res.log = log_path.read_text(encoding="utf-8", errors="replace")
    log_path.unlink(missing_ok=True)
    return res


__all__ = ["CalibrationBenchResult", "calibrate_on_bench"]
