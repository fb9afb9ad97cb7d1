"""The controller as its own process: injection -> Set_Input_Vel latency, and its CPU share.

``python -m bench.process_bench [--duration-s 30] [--rt-priority N]`` prints a table;
:func:`run` returns the figures. Benchmark, not a test: nothing asserts.

Both intent timings are measured in one run, one after the other: ``sample`` (the
intent step on each sample as it arrives, the vehicle file as it ships) and
``fixed_rate`` (the former 150 Hz intent ticks: the same file with
``intent.trigger: fixed_rate``, a copy in a temporary folder), each for
``duration_s``, and the CPU share's ratio sample / fixed_rate.

Method. ``qolo-controller --adc inject`` runs as its own process on a udp_multicast
group of its own, with the two simulated drives in a ``hil drive-sim`` process on
the same group. This process sends samples to the injection port at the ADC's
sample rate (``intent.rate_hz``, 150 Hz; the values vary a little: never "stuck")
and listens on the bus. Once the controller
reports READY (its status frame), it repeats for ``duration_s``: neutral for
240 ms, then a forward lean (every FSR at ``LEAN_MV``, P above p_neutral) for
60 ms. Latency = from sending the first lean sample (``time.monotonic_ns`` just
before ``sendto``) to receiving the first Set_Input_Vel with a non-zero velocity
(``time.monotonic_ns`` when ``recv`` returns in the listener thread): the path
UDP -> intent step (on the sample; or the next 150 Hz tick) -> motion tick (500 Hz)
-> CAN (udp_multicast) -> us: sample-driven, up to one motion period of waiting by
design; at a fixed rate, up to one intent period more. The program's CPU
share is its utime + stime (``/proc/PID/stat``) over the measurement window,
divided by the window's wall time. The in-process controller's tick cost
(``bench.tick_bench``) is measured in the same run, beside it.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import can
import numpy as np

from firmware_bridge.adc.inject import encode_datagram
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.status import STATUS_FRAME_ID, decode_status
from firmware_bridge.config import load_vehicle
from firmware_bridge.states import ControllerState

ROOT = Path(__file__).resolve().parent.parent
VEHICLE = ROOT / "scenarios/process/vehicles/qolo_process.yaml"
PROFILE = ROOT / "scenarios/process/vehicles/qolo_nominal.yaml"
LEAN_MV, NEUTRAL_MV = 1500.0, 5.0
LEAN_S, NEUTRAL_S = 0.06, 0.24
READY_TIMEOUT_S = 60.0
TRIGGERS = ("sample", "fixed_rate")


class Listener(threading.Thread):
    """Every frame on the group, stamped with monotonic ns on receipt."""

    def __init__(self, group: str, port: int, rt_priority: int | None) -> None:
        super().__init__(daemon=True)
        self.rt_priority = rt_priority
        self.bus = can.Bus(interface="udp_multicast", channel=group, port=port)
        self.stop = threading.Event()
        self.state: int | None = None
        self.first_moving: list[int] = []   # rx times of non-zero Set_Input_Vel
        self._armed = False
        self._lock = threading.Lock()

    def arm(self) -> None:
        with self._lock:
            self._armed = True

    def run(self) -> None:
        # the same priority as the sender: a starved thread holding the GIL would
        # hold up the sender (priority inversion through the GIL)
        _realtime(0, self.rt_priority)
        while not self.stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is None:
                continue
            t = time.monotonic_ns()
            aid = msg.arbitration_id
            if aid == STATUS_FRAME_ID and len(msg.data) == 8:
                self.state = decode_status(msg.data).state
            elif aid & 0x1F == oc.CMD_SET_INPUT_VEL and msg.dlc == 8:
                vel, _ = oc.unpack_ff(bytes(msg.data))
                with self._lock:
                    if self._armed and vel != 0.0:
                        self._armed = False
                        self.first_moving.append(t)

    def close(self) -> None:
        self.stop.set()
        self.join(2.0)
        self.bus.shutdown()


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _realtime(pid: int, prio: int | None) -> None:
    if prio is None:
        return
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(prio))
    except (OSError, AttributeError):
        pass


def vehicle_file(trigger: str, folder: Path) -> Path:
    """The process vehicle file with ``intent.trigger: trigger`` (a copy in ``folder``
    beside its nominal profile for ``fixed_rate``, its latency bound raised to what a
    fixed rate allows), or the file itself for ``sample``."""
    if trigger == "sample":
        return VEHICLE
    text = VEHICLE.read_text()
    for old, new in (("trigger: sample", f"trigger: {trigger}"),
                     ("sample_to_command_s: 0.0025", "sample_to_command_s: 0.01")):
        if old not in text:
            raise SystemExit(f"{VEHICLE}: no {old!r} to change for the {trigger} run")
        text = text.replace(old, new, 1)
    out = folder / VEHICLE.name
    out.write_text(text)
    (folder / PROFILE.name).write_text(PROFILE.read_text())
    return out


def measure(duration_s: float, rt_priority: int | None,
            vehicle_path: Path = VEHICLE) -> dict[str, Any]:
    vehicle = load_vehicle(vehicle_path)
    n = len(vehicle.channels)
    sample_period_s = 1.0 / vehicle.intent.rate_hz  # the ADC's sample rate
    _realtime(0, rt_priority)  # the sender and listener too: a late sample is a stale fault
    group = f"ff15::b:{os.getpid() & 0xFFFF:x}:{time.monotonic_ns() & 0xFFFF:x}"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # a udp_multicast port of our own: python-can's default port is shared by every
    # group on the host, so other runs' frames would reach us
    can_port = random.randint(20_000, 60_000)
    sim = subprocess.Popen([sys.executable, "-m", "hil.cli.main", "drive-sim", "--interface",
                            "udp_multicast", "--channel", group, "--vehicle", str(vehicle_path),
                            "--can-option", f"port={can_port}",
                            "--duration", str(duration_s + READY_TIMEOUT_S + 30)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    _realtime(sim.pid, rt_priority)
    listener = Listener(group, can_port, rt_priority)
    listener.start()
    time.sleep(2.0)  # the simulators' import and first heartbeats
    cmd = [sys.executable, "-m", "firmware_bridge", "--vehicle", str(vehicle_path), "--profile",
           str(PROFILE), "--adc", "inject", "--adc-address", f"127.0.0.1:{port}",
           "--interface", "udp_multicast", "--channel", group,
           "--can-option", f"port={can_port}",
           # the flight recorder on (the default), into a folder of the bench's own
           "--record-dir", tempfile.mkdtemp(prefix="qolo-rec-")]
    if rt_priority is not None:
        cmd += ["--rt-priority", str(rt_priority)]
    log = tempfile.TemporaryFile()  # noqa: SIM115  # closed in the finally below
    prog = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, cwd=ROOT)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    seq = 0

    def send(mv: float) -> int:
        nonlocal seq
        vals = [mv + seq % 7 * 0.1] * 5 + [NEUTRAL_MV + seq % 5 * 0.1] * (n - 5)
        t = time.monotonic_ns()
        tx.sendto(encode_datagram(seq, t, vals), ("127.0.0.1", port))
        seq += 1
        return t

    grid = [time.monotonic(), 0]  # one sample grid for the whole run: start (s), k

    def hold(mv: float, secs: float) -> int:
        """Samples of ``mv`` for ``secs`` on the run's grid (every ``sample_period_s``,
        no drift, none sent closer than a period when a hold follows another); the
        send time of the first (ns)."""
        start, k = grid
        due = start + k * sample_period_s
        first: int | None = None
        end = time.monotonic() + secs
        while first is None or due < end:
            time.sleep(max(0.0, due - time.monotonic()))
            t = send(mv)
            first = t if first is None else first
            k += 1
            due = start + k * sample_period_s
            if due < time.monotonic():  # held up for periods: the grid from now
                start, k = time.monotonic(), 0
                due = start
        grid[0], grid[1] = start, k
        return first

    out: dict[str, Any] = {}
    try:
        end = time.monotonic() + READY_TIMEOUT_S
        while listener.state != int(ControllerState.READY) and time.monotonic() < end:
            hold(NEUTRAL_MV, 0.05)
        if listener.state != int(ControllerState.READY):
            log.seek(0)
            faults = [x for x in log.read().decode().splitlines() if "fault" in x]
            return {"error": f"controller never READY (state {listener.state}): "
                    f"{faults[-1] if faults else 'no fault logged'}"}
        sends: list[int] = []
        cpu0, wall0 = _cpu_s(prog.pid), time.monotonic()
        end = wall0 + duration_s
        while time.monotonic() < end:
            hold(NEUTRAL_MV, NEUTRAL_S)
            listener.arm()
            sends.append(hold(LEAN_MV, LEAN_S))
        cpu1, wall1 = _cpu_s(prog.pid), time.monotonic()
        hold(NEUTRAL_MV, NEUTRAL_S)
        hold(NEUTRAL_MV, 0.1)  # still flowing: a gap past stale_sample_s is a fault
        rx = listener.first_moving
        lat = []
        for t_send in sends:  # the first non-zero command after each lean's first sample
            later = [t for t in rx if t > t_send]
            if later and later[0] - t_send < (LEAN_S + NEUTRAL_S) * 1e9:
                lat.append(later[0] - t_send)
        lat_us = np.array(lat, dtype=float) / 1e3
        out = {"cycles": len(sends), "measured": int(lat_us.size),
               "latency_p50_us": round(float(np.percentile(lat_us, 50)), 1) if lat else None,
               "latency_p99_us": round(float(np.percentile(lat_us, 99)), 1) if lat else None,
               "latency_max_us": round(float(lat_us.max()), 1) if lat else None,
               "motion_period_us": 1e6 / vehicle.motion.rate_hz,
               "intent_period_us": round(1e6 / vehicle.intent.rate_hz, 1),
               "trigger": vehicle.intent.trigger,
               "cpu_share": round((cpu1 - cpu0) / (wall1 - wall0), 3),
               "window_s": round(wall1 - wall0, 2), "rt_priority": rt_priority,
               "final_state": ControllerState(listener.state).name
               if listener.state is not None else None}
        log.seek(0)
        faults = [x.split(": ", 1)[-1] for x in log.read().decode().splitlines()
                  if " fault " in x]
        out["faults"] = faults
    finally:
        prog.send_signal(signal.SIGTERM)
        try:
            out["exit_code"] = prog.wait(20)
        except subprocess.TimeoutExpired:
            prog.kill()
            out["exit_code"] = "killed"
        sim.terminate()
        sim.wait(10)
        listener.close()
        tx.close()
        log.close()
    return out


def run(duration_s: float = 30.0, rt_priority: int | None = None,
        quick: bool = False) -> dict[str, Any]:
    """Process latency and CPU share of both intent timings (:data:`TRIGGERS`, one after
    the other), beside the in-process tick cost (µs)."""
    from bench import tick_bench

    with tempfile.TemporaryDirectory() as tmp:
        modes = {trig: measure(duration_s, rt_priority, vehicle_file(trig, Path(tmp)))
                 for trig in TRIGGERS}
    proc = modes["sample"]
    old = modes["fixed_rate"]
    if "error" not in proc and "error" not in old and old["cpu_share"]:
        proc["cpu_ratio_vs_fixed_rate"] = round(proc["cpu_share"] / old["cpu_share"], 2)
    tick = tick_bench.run(quick=quick)
    return {"source": "bench/process_bench.py", "process": proc, "fixed_rate": old,
            "in_process_tick": {k: tick[k] for k in ("total_median_us", "total_p99_us",
                                                     "median_us", "p99_us", "budget_us")}}


def _mode_lines(p: dict[str, Any]) -> list[str]:
    if "error" in p:
        return [f"  process bench: {p['error']}"]
    return [
        (f"intent {p['trigger']} ({p['measured']} of {p['cycles']} lean steps, "
         f"{p['window_s']} s, SCHED_FIFO {p['rt_priority']}):"),
        (f"  injection -> first Set_Input_Vel  p50 {p['latency_p50_us']} us  p99 "
         f"{p['latency_p99_us']} us  max {p['latency_max_us']} us  (motion period "
         f"{p['motion_period_us']:.0f} us, intent period {p['intent_period_us']} us)"),
        (f"  CPU share of the program at {1e6 / p['motion_period_us']:.0f} Hz: "
         f"{p['cpu_share']:.1%}; exit code {p['exit_code']}; state at the end "
         f"{p['final_state']}; faults during the window: {p['faults'] or 'none'}"),
    ]


def table(r: dict[str, Any]) -> str:
    p, t = r["process"], r["in_process_tick"]
    ratio = p.get("cpu_ratio_vs_fixed_rate")
    return "\n".join([
        "qolo-controller as a process, both intent timings in one run:",
        *_mode_lines(p), *_mode_lines(r["fixed_rate"]),
        f"CPU share sample / fixed_rate: {ratio if ratio is not None else 'n/a'}",
        (f"in-process controller tick (same run): median {t['total_median_us']} us, p99 "
         f"{t['total_p99_us']} us (ours without the bus: {t['median_us']} / {t['p99_us']} us)"),
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--rt-priority", type=int, default=None)
    ap.add_argument("--quick", action="store_true", help="5 s a mode, a short tick bench")
    a = ap.parse_args(argv)
    r = run(5.0 if a.quick else a.duration_s, a.rt_priority, quick=a.quick)
    print(table(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
