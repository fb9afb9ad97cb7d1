"""Process mode's bench side: the simulated drives, the injected samples and the bus
read, in wall-clock time (:class:`ProcessRun`).

The bench reads the bus through its own socket (a "spy"), with a wide receive
buffer (:data:`RECEIVE_BUFFER_BYTES`) so a starved bench loses no frame it has not
read yet; the frames it kept are the run's observation (:mod:`hil.dut.process.table`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import numpy as np

from firmware_bridge.adc.inject import encode_datagram
from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.log import CanLog
from firmware_bridge.config import CanConfig, VehicleConfig
from firmware_bridge.rt import gc_paused
from hil.checks.bench import BenchParams
from hil.dut.faults import sim_faults
from hil.dut.pins.chain import DacChain
from hil.dut.pins.faults import pin_steps
from hil.dut.pins.sink import DacSink
from hil.dut.process.setup import NS_PER_S, stop_within_s
from hil.dut.process.table import ObservedTable, observed_signals
from hil.scenario import faults as sf
from hil.scenario import schema as sc
from hil.sim.base import SimPairABC
from hil.sim.faults import FaultStep
from hil.sim.registry import make_sim_pair

#: receive buffer asked for the bench's sockets on the bus (bytes; the kernel caps it at
#: net.core.rmem_max): a starved bench must not lose frames it has not read yet
RECEIVE_BUFFER_BYTES = 4 << 20


def _bus_socket(bus: can.BusABC) -> socket.socket | None:
    """The socket under a python-can udp_multicast or socketcan bus, else None."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None) or getattr(
        bus, "socket", None)
    return sock if isinstance(sock, socket.socket) else None


def _widen_receive_buffer(bus: can.BusABC) -> socket.socket | None:
    """Ask for :data:`RECEIVE_BUFFER_BYTES` of receive buffer on ``bus``'s socket (where
    it has one and the kernel allows it); returns the socket."""
    sock = _bus_socket(bus)
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
    return sock


def _status_faulted(msg: can.Message) -> bool:
    """Whether a status frame of the program shows a latched fault cause."""
    from firmware_bridge.can.status import decode_status

    try:
        return decode_status(msg.data).fault_cause != 0
    except ValueError:
        return False


def socket_drops(sock: socket.socket | None) -> int | None:
    """Datagrams the kernel dropped for ``sock`` (receive buffer full), from
    ``/proc/net/udp6`` / ``udp`` by the socket's inode; None where not known."""
    if sock is None or sock.type != socket.SOCK_DGRAM:
        return None
    try:
        inode = str(os.fstat(sock.fileno()).st_ino)
    except OSError:
        return None
    for table in ("/proc/net/udp6", "/proc/net/udp"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            if len(f) >= 13 and f[9] == inode:
                return int(f[-1])
    return None


class ProcessRun:
    """The bench side of one process run: drives, injection, observation.

    :meth:`execute` starts the program and runs the bench's loop in wall-clock time
    (the simulated drives' tick, the bus read, the stimulus and the fault timeline);
    :meth:`close` releases everything (safe to call twice).
    """

    def __init__(self, vehicle: VehicleConfig, scn: sc.Scenario, cfg: CanConfig, stim: Any,
                 rng: np.random.Generator, inject_port: int, can_log_path: Path | None, *,
                 simulate_drives: bool = True, should_stop: Callable[[], bool] | None = None,
                 linger_s: float = 0.1, params: BenchParams | None = None,
                 chain: DacChain | None = None, sink: DacSink | None = None) -> None:
        self.vehicle, self.scn = vehicle, scn
        #: what the bench's own loop got of SCHED_FIFO (set by the caller that asked)
        self.bench_realtime = "not requested"
        #: the bench config (its observation: how exactly the bench sees the program)
        self.params = params or BenchParams()
        self.stim = stim
        #: --stimulus dac: the samples go to the DAC (else to the injection port)
        self.chain = chain
        #: hil bench --stimulus dac: the samples go to the bench's DAC through spidev
        self.sink = sink
        self.t0_mono_ns: int | None = None
        #: --stimulus dac: every conversion the program read (DacChain.table), after close
        self.pins_table: dict[str, np.ndarray] | None = None
        #: --stimulus dac: when the stimulus watchdog stopped the program (s of run time)
        self.watchdog_t_s: float | None = None
        #: the program's status frames showed a latched fault (it is stopping already)
        self.program_faulted = False
        self._should_stop = should_stop
        self._linger_s = linger_s
        self.stopped_early_t_s: float | None = None   # should_stop ended the run (s)
        self.spy = open_bus(cfg)
        self._spy_socket = _widen_receive_buffer(self.spy)
        self.sim_bus: can.BusABC | None = None
        self.sims: SimPairABC | None = None
        if simulate_drives:
            self.sim_bus = open_bus(cfg)
            _widen_receive_buffer(self.sim_bus)
            self.sims = make_sim_pair(self.sim_bus, vehicle, rng=rng,
                                      tick_rate_hz=vehicle.motion.rate_hz, params=scn.drives)
        self.can_log = CanLog(can_log_path) if can_log_path is not None else None
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = ("127.0.0.1", inject_port)
        self.frames: list[can.Message] = []
        self.proc: subprocess.Popen[bytes] | None = None
        self.t0_real: float | None = None
        self.start_s: float | None = None         # the program's start to its first frame
        self.exit_code: int | None = None
        self.events: list[tuple[float, str]] = []
        self.seq = 0
        self.killed_t_s: float | None = None      # when the bench sent SIGKILL
        #: the end's SIGTERM to the program's exit (s; None: not stopped by the bench) and
        #: whether the bench had to kill it past :func:`stop_within_s`
        self.stop_exit_s: float | None = None
        self.stop_killed = False
        #: when the end's SIGTERM went to the running program (s of run time; None: it
        #: had ended before, or the bench did not start it)
        self.stop_sent_t_s: float | None = None
        self.died_t_s: float | None = None        # when the bench saw the process gone
        self.drives_idle_t_s: float | None = None  # both simulated drives IDLE after the kill
        #: a dut_freeze: (SIGSTOP at, SIGCONT at) s of run time, from the scenario
        self.freeze: tuple[float, float] | None = next(
            ((f.t_s, f.until_s) for f in scn.faults if isinstance(f, sf.DutFreeze)), None)
        self.frozen_t_s: float | None = None       # when the bench sent SIGSTOP
        self.resumed_t_s: float | None = None      # when the bench sent SIGCONT
        self.sent_t_s: list[float] = []
        self.sent_idx: list[int] = []
        #: the simulated drives' own wheel speeds at each bench tick (s of scenario time,
        #: rad/s left, right): the pose's source when the bench simulates the drives
        self.true_wheels: list[tuple[float, float, float]] = []
        self.observer_drops: int | None = None
        #: faults that act at the drives' start-up (t_s 0 only) and stay, armed before the
        #: program starts: its first frames (the SDO configuration) may come before its
        #: first status frame, the scenario's t = 0
        self._armed: list[FaultStep] = []
        self._actions = self._drive_actions()

    def _drive_actions(self) -> list[FaultStep]:
        pins = [] if self.chain is None else pin_steps(self.scn, self.chain)
        if self.sims is None:
            return pins   # external drives: drive faults are refused at start
        faults = sim_faults(self.scn, self.vehicle)
        armed = [f for f in faults if f.label in sf.STARTUP_FAULT_KINDS and f.until_s is None]
        self._armed = self.sims.timeline(armed)
        drive = self.sims.timeline([f for f in faults if f not in armed])
        return sorted(drive + pins, key=lambda s: s.t_s) if pins else drive

    def _send_sample(self, i: int, t_mono_ns: int) -> None:
        vals = self.stim.values[i]
        if self.chain is not None:
            self.chain.send(vals, t_mono_ns)
            return
        if self.sink is not None:
            self.sink.send(vals.tolist())
            return
        self.tx.sendto(encode_datagram(self.seq, t_mono_ns, vals.tolist()), self.addr)
        self.seq = (self.seq + 1) & 0xFFFFFFFF

    def _freeze_step(self, rel_ns: int) -> None:
        """A dut_freeze: SIGSTOP the program at its start, SIGCONT it at its end."""
        if self.freeze is None or self.proc is None:
            return
        t_stop, t_cont = self.freeze
        if self.frozen_t_s is None and rel_ns >= t_stop * NS_PER_S:
            self.proc.send_signal(signal.SIGSTOP)
            self.frozen_t_s = rel_ns / NS_PER_S
            self.events.append((self.frozen_t_s, "controller frozen (SIGSTOP)"))
        elif (self.frozen_t_s is not None and self.resumed_t_s is None
                and rel_ns >= t_cont * NS_PER_S):
            self.proc.send_signal(signal.SIGCONT)
            self.resumed_t_s = rel_ns / NS_PER_S
            self.events.append((self.resumed_t_s, "controller resumed (SIGCONT)"))

    def _watchdog_step(self, rel_ns: int) -> None:
        """--stimulus dac: the stimulus watchdog; when it trips while the program has not
        latched a fault of its own (a stopping vehicle needs no stop), SIGTERM (the
        program's controlled stop) and the bench keeps observing."""
        if (self.chain is None or self.watchdog_t_s is not None or self.proc is None
                or self.program_faulted):
            return
        why = self.chain.watchdog()
        if why is not None:
            self.watchdog_t_s = rel_ns / NS_PER_S
            self.events.append((self.watchdog_t_s, f"{why}: SIGTERM to the controller"))
            self.proc.send_signal(signal.SIGTERM)

    def _drain(self) -> None:
        msg = self.spy.recv(0.0)
        while msg is not None:
            self.frames.append(msg)
            if self.can_log is not None:
                self.can_log(msg)
            if self._is_controller(msg):
                if self.t0_real is None:
                    self.t0_real = msg.timestamp
                if self.chain is not None and not self.program_faulted:
                    self.program_faulted = _status_faulted(msg)
            msg = self.spy.recv(0.0)

    def _run_s(self, now_ns: int) -> float:
        """A monotonic time as s of run time (from the program's first frame; 0 before)."""
        return 0.0 if self.t0_mono_ns is None else (now_ns - self.t0_mono_ns) / NS_PER_S

    def _is_controller(self, msg: can.Message) -> bool:
        from firmware_bridge.can.status import STATUS_FRAME_ID

        return msg.arbitration_id == STATUS_FRAME_ID

    def execute(self, cmd: list[str] | None, log_path: Path) -> None:
        """Start the program (``cmd``; None: it runs already, started by the user: its
        first frame is awaited as a start's would be, it is not stopped at the end) and run
        the bench's loop until the scenario's end; then its controlled stop."""
        period_ns = NS_PER_S // self.vehicle.motion.rate_hz
        start_within_ns = round(self.params.observation.program_start_timeout_s * NS_PER_S)
        mono0 = time.monotonic_ns()
        # the loop keeps every frame it sees: a full collection of that heap in the middle
        # of a run stalled the bench's sample sender past the program's stale bound
        # (sensor_stale on a quiet machine), so, as hil bench's loop does, everything is
        # collected and frozen first and the collector stays off while the run lasts
        # (garbage without cycles is freed as it goes; a run is bounded by duration_s)
        for step in self._armed:
            step.apply()
            self.events.append((0.0, step.text))
        with log_path.open("wb") as log_file, gc_paused():
            if cmd is not None:
                self.proc = subprocess.Popen(
                    cmd, stdout=subprocess.DEVNULL, stderr=log_file,
                    env=None if self.chain is None else self.chain.program_env())
            stim_t = self.stim.t_ns
            frozen = self.stim.frozen
            n = len(stim_t)
            i = 0
            end_ns = round(self.scn.duration_s * NS_PER_S)
            t0_mono: int | None = None
            next_tick = mono0
            last_neutral = 0
            acts, a = self._actions, 0
            while True:
                now = time.monotonic_ns()
                if self.sims is not None:
                    self.sims.tick(now - mono0)
                self._drain()
                if t0_mono is None:
                    if self.t0_real is not None:   # the controller's first frame
                        t0_mono = now - round((time.time() - self.t0_real) * NS_PER_S)
                        self.t0_mono_ns = t0_mono
                        self.start_s = (t0_mono - mono0) / NS_PER_S
                    elif now - last_neutral >= NS_PER_S // 200:
                        self._send_sample(0, now)
                        last_neutral = now
                    if self.proc is not None and self.proc.poll() is not None:
                        self.exit_code = self.proc.returncode
                        self.events.append((0.0, (f"controller exited with code "
                                                 f"{self.exit_code} before its first frame")))
                        return
                    if now - mono0 > start_within_ns:
                        self.events.append((0.0, (
                            "controller sent no frame within "
                            f"{self.params.observation.program_start_timeout_s:g} s "
                            "(observation.program_start_timeout_s)")))
                        return
                else:
                    rel = now - t0_mono
                    if self.sims is not None:
                        self.true_wheels.append((rel / NS_PER_S, *self.sims.wheel_speeds_radps()))
                    while i < n and stim_t[i] <= rel:
                        if frozen is None or not frozen[i]:
                            self._send_sample(i, now)
                            self.sent_t_s.append(rel / NS_PER_S)
                            self.sent_idx.append(i)
                        i += 1
                    while a < len(acts) and acts[a].t_s * NS_PER_S <= rel:
                        acts[a].apply()
                        self.events.append((rel / NS_PER_S, acts[a].text))
                        a += 1
                    self._watchdog_step(rel)
                    kill = self.scn.dut_kill_s
                    if (kill is not None and self.killed_t_s is None and self.proc is not None
                            and rel >= kill * NS_PER_S):
                        self.proc.send_signal(signal.SIGKILL)
                        self.killed_t_s = rel / NS_PER_S
                        self.events.append((self.killed_t_s, "controller killed (SIGKILL)"))
                    self._freeze_step(rel)
                    if ((self.killed_t_s is not None or self.frozen_t_s is not None)
                            and self.drives_idle_t_s is None
                            and self.sims is not None
                            and not any(d.running for d in self.sims.drives)):
                        self.drives_idle_t_s = rel / NS_PER_S
                        self.events.append((self.drives_idle_t_s, ("both drives IDLE "
                                                                  "(their command watchdog)")))
                    if rel >= end_ns:
                        break
                    if self._should_stop is not None and self._should_stop():
                        self.stopped_early_t_s = rel / NS_PER_S
                        self.events.append((self.stopped_early_t_s,
                                            "bench stop requested: SIGTERM to the controller"))
                        break
                    if (self.proc is not None and self.proc.poll() is not None
                            and self.exit_code is None):
                        self.exit_code = self.proc.returncode
                        self.died_t_s = rel / NS_PER_S
                        self.events.append((self.died_t_s, (f"controller died (exit code "
                                                           f"{self.exit_code})")))
                next_tick += period_ns
                delay = next_tick - time.monotonic_ns()
                if delay > 0:
                    time.sleep(delay / NS_PER_S)
                else:
                    next_tick = time.monotonic_ns()
            self._stop(mono0)

    def _stop(self, mono0: int) -> None:
        """SIGTERM (the program's controlled stop); keep the drives and the observer
        running until it exits; a program the bench did not start: only the linger."""
        if self.proc is None:
            self._linger(mono0)
            return
        term_ns = time.monotonic_ns()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.stop_sent_t_s = self._run_s(term_ns)
        within_s = stop_within_s(self.vehicle, self.params)
        deadline_ns = term_ns + round(within_s * NS_PER_S)
        while self.proc.poll() is None and time.monotonic_ns() < deadline_ns:
            if self.sims is not None:
                self.sims.tick(time.monotonic_ns() - mono0)
            self._drain()
            time.sleep(0.002)
        if self.proc.poll() is None:
            self.proc.kill()
            self.stop_killed = True
            self.events.append((self._run_s(time.monotonic_ns()), (
                f"controller still running {within_s:g} s after SIGTERM: "
                "killed by the bench (SIGKILL)")))
        code = self.proc.wait()
        self.stop_exit_s = (time.monotonic_ns() - term_ns) / NS_PER_S
        if self.exit_code is None:
            self.exit_code = code
        self._linger(mono0)

    def _linger(self, mono0: int) -> None:
        linger_end = time.monotonic() + self._linger_s
        while time.monotonic() < linger_end:
            if self.sims is not None:
                self.sims.tick(time.monotonic_ns() - mono0)
            self._drain()
            time.sleep(0.005)

    def close(self) -> None:
        self.observer_drops = socket_drops(self._spy_socket)
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        with contextlib.suppress(Exception):
            self.tx.close()
        for bus in (self.sim_bus, self.spy):
            if bus is not None:
                with contextlib.suppress(Exception):
                    bus.shutdown()
        if self.can_log is not None:
            self.can_log.stop()
        if self.sink is not None:
            self.sink.close()
            self.sink = None
        if self.chain is not None:
            if self.t0_mono_ns is not None and self.pins_table is None:
                self.pins_table = self.chain.table(self.t0_mono_ns)
            self.chain.close()

    def dut_record(self) -> dict[str, Any]:
        died = self.died_t_s is not None
        return {"mode": "process", "exit_code": self.exit_code, "died": died,
                "died_t_s": None if self.died_t_s is None else round(self.died_t_s, 4),
                "killed_t_s": None if self.killed_t_s is None else round(self.killed_t_s, 4),
                "stop_exit_s": None if self.stop_exit_s is None else round(self.stop_exit_s, 4),
                "killed_after_stop": self.stop_killed,
                "drives_idle_t_s": (None if self.drives_idle_t_s is None
                                    else round(self.drives_idle_t_s, 4)),
                **({} if self.freeze is None else {
                    "frozen_t_s": None if self.frozen_t_s is None else round(self.frozen_t_s, 4),
                    "resumed_t_s": (None if self.resumed_t_s is None
                                    else round(self.resumed_t_s, 4))}),
                "start_s": None if self.start_s is None else round(self.start_s, 4),
                "samples_sent": len(self.sent_idx), "frames_observed": len(self.frames),
                # frames the kernel dropped before the bench read them (None: not known)
                "frames_dropped_by_observer": self.observer_drops,
                "events": [{"t_s": round(t, 4), "text": x} for t, x in self.events]}

    def signals(self) -> ObservedTable:
        """The observed tables (the signals the checks judge, the full table for
        signals.csv) and each row's command spread."""
        return observed_signals(
            self.vehicle, self.frames, t0_real=self.t0_real, duration_s=self.scn.duration_s,
            delivery_tolerance_s=self.params.observation.delivery_tolerance_s, stim=self.stim,
            sent_t_s=self.sent_t_s, sent_idx=self.sent_idx, bench_events=self.events,
            true_wheels=self.true_wheels if self.sims is not None else None)


__all__ = ["RECEIVE_BUFFER_BYTES", "ProcessRun", "socket_drops"]
