"""The bench on real SocketCAN (``vcan0``/``vcan1``), with can-utils as independent peers.

Run by ``scripts/vm-socketcan`` inside a Linux VM whose kernel has vcan (the lane
sets up ``vcan0`` and ``vcan1`` and puts can-utils on ``PATH``); everywhere else
every test here skips with the reason. All processes run in wall-clock time at
the timing of the emulation vehicle ``qolo_vm`` (``firmware_bridge/vehicles/
qolo_vm.yaml``) with the bench bounds of ``tests/vm/bench_vm.yaml``: under qemu's
software emulation a python-can frame costs 0.5-5 ms, ~100x native. As in
``tests/hil/run/test_bench.py``, the loop-timing checks (jitter, overruns, sample to
frame) are reported but are not pass criteria; safety, tracking and link checks are.

* ``hil bench`` (forward, backward) against ``hil drive-sim`` in another process,
  with ``candump`` recording the bus (``tests/support/candump.py``: its buffer sized,
  its own drops counted, the capture bracketed by marker frames): every frame of the
  bench's CAN log is in candump's capture with the same id, flags and bytes, in order
  per id, and a frame missing is either one candump counted as dropped (reported) or
  one that never reached the bus (a failure);
* a drive killed mid-run (``hil drive-sim`` per drive): the safe stop;
* faults injected by the kernel, not by our simulator: a ``cangw`` route between
  ``vcan0`` (bench) and ``vcan1`` (drives) deleted for the right drive's frames,
  and ``tc qdisc ... netem loss 100%`` on ``vcan0``: the same safe stop;
* ``canplayer`` replaying a candump-format log (frames encoded by cantools from
  the DBC) onto ``vcan0`` while our ODrive link listens;
* ``hil bench --dut process``: ``qolo-controller --adc inject`` as its own process on
  ``vcan0`` against ``hil drive-sim``, seen by the bench only on the bus, candump
  witnessing: the checks judged from frames, the controlled stop, every frame of the
  bench's log in candump's capture.
"""

from __future__ import annotations

import contextlib
import faulthandler
import json
import math
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from firmware_bridge.can.odrive import OdriveCanSimple
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.protocol import DriveSide
from firmware_bridge.config import load_vehicle
from hil.cli.main import main as hil_main
from tests.support import forked
from tests.support.can_env import vcan0_unusable
from tests.support.candump import Candump, Capture, compare
from tests.support.processes import end
from tests.support.timing_checks import BENCH_LOOP_TIMING

ROOT = Path(__file__).resolve().parents[2]
VM = ROOT / "tests" / "vm"
VEHICLE = "qolo_vm"
DBC = ROOT / "firmware_bridge" / "can" / "odrive" / "odrive_cansimple_0.6.dbc"  # qolo_vm: "0.6"
SCALE = 0.25                 # the bench's default limits scale, restated
V_MAX_MPS = 1.5              # qolo_vm.yaml limits, restated
V_BACK_MAX_MPS = 0.7
A_EMERGENCY_MPS2 = 3.0       # kept unscaled by the bench
A_MAX_MPS2 = 1.5             # qolo_vm.yaml limits, restated (scaled by the bench)
T_S = 1 / 50                 # qolo_vm motion period
INTENT_TICKS = 1             # qolo_vm intent period (50 Hz) in motion ticks
HOST_CMDS = (oc.CMD_SET_INPUT_VEL, oc.CMD_SET_AXIS_STATE)
START_TIMEOUT_S = 180.0      # a process's first line (its set-up under emulation)
BENCH_TIMEOUT_S = 300.0      # one hil bench process, start-up included
#: the netem outage: longer than qolo_vm's feedback timeout (1.5 s, the controller
#: faults) and the drives' command watchdog (2.0 s, they stop by themselves)
OUTAGE_S = 4.0
#: motor turns/s above which the drive simulator's status line means "driving"
DRIVING_TURNS_S = 1.0


def _unusable() -> str | None:
    why = vcan0_unusable()
    if why is not None:
        return f"socketcan: {why} (scripts/vm-socketcan runs these in a VM)"
    missing = [t for t in ("candump", "canplayer", "cangw", "tc") if shutil.which(t) is None]
    if missing:
        return f"not on PATH: {', '.join(missing)} (can-utils, iproute2)"
    return None


_WHY = _unusable()
pytestmark = [pytest.mark.socketcan, pytest.mark.skipif(_WHY is not None, reason=str(_WHY))]

#: what the lane's ``hil`` processes import (drive-sim, a bench on SocketCAN, process mode),
#: loaded once into this process for :class:`Proc`'s forks
PRELOAD = ("hil.cli.drive_sim", "hil.cli.bench", "hil.run.bench_process",
           "hil.dut.drive_frames.odrive", "can.interfaces.socketcan", "numpy.random")
if _WHY is None:
    forked.preload(PRELOAD)


# -- processes -------------------------------------------------------------------------------
def _log_dir() -> Path:
    """Where child processes' output goes: the lane's artifacts, else a temporary folder."""
    test = os.environ.get("PYTEST_CURRENT_TEST", "test").split("::")[-1].split(" ")[0]
    base = os.environ.get("QOLO_VM_ARTIFACTS") or tempfile.gettempdir()
    folder = Path(base) / "processes" / re.sub(r"[^\w.-]", "_", test)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


class Proc:
    """A ``hil`` command (``hil ARGS...``) in a child process of its own, forked from this
    one (``tests/support/forked.py``: the modules a ``hil`` process imports are loaded
    here once, :data:`PRELOAD`, instead of in every new interpreter under emulation),
    whose stdout lines are collected by a thread (and copied, with its stderr, to files
    named after ``name``)."""

    def __init__(self, hil_args: list[str], name: str) -> None:
        self.name = name
        stem = _log_dir() / re.sub(r"[^\w.-]", "_", name)
        self.err_path = stem.with_suffix(".stderr")
        self._err = self.err_path.open("w")
        self._out = stem.with_suffix(".stdout").open("w")
        # a group of its own: a bench's program (--dut process) ends with it
        self.p = forked.start(hil_main, hil_args, argv0="hil", stderr=self._err, cwd=ROOT)
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self.lines.append(line.rstrip("\n"))
            self._out.write(f"{time.monotonic():.3f} {line}")
            self._out.flush()

    def stderr(self) -> str:
        self._err.flush()
        return self.err_path.read_text()

    def wait_line(self, pattern: str, timeout_s: float) -> str:
        """The first stdout line matching ``pattern`` (regex); fails the test on timeout."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for line in list(self.lines):
                if rx.search(line):
                    return line
            if self.p.poll() is not None and not self._t.is_alive():
                break
            time.sleep(0.1)
        pytest.fail(f"{self.name}: no line matching {pattern!r} within {timeout_s:g} s "
                    f"(exit {self.p.poll()}; last: {self.lines[-3:]})")

    def stop(self, sig: int = signal.SIGTERM) -> None:
        """``sig`` to the process and its group, SIGKILL after 20 s (what is left too)."""
        end(self.p, sig)


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    started: list[Proc] = []
    yield started
    for p in reversed(started):
        p.stop(signal.SIGKILL)


@pytest.fixture
def candump(tmp_path: Path) -> Iterator[Callable[..., Candump]]:
    """``candump(channel, name="candump.log")``: a witness on ``channel``, closed at the
    end of the test whatever happens."""
    made: list[Candump] = []

    def make(channel: str, name: str = "candump.log") -> Candump:
        made.append(Candump(channel, tmp_path / name))
        return made[-1]

    yield make
    for d in made:
        d.close()


#: SCHED_FIFO of the guest's ``hil drive-sim``: above the bench's observer (20), below
#: the program (30), as the host's tests run theirs above normal priority. Real drives are
#: their own hardware; at SCHED_OTHER under emulation the two real-time processes left
#: the simulator no CPU for 1.5 s once (a fresh-clone CI, 2026-12-24: the program latched
#: DRIVE_FEEDBACK_MISSING, left, 1.50067 s of 1.5 s, before the lean), and its tracking
#: lagged on a slower host before.
DRIVE_SIM_RT_PRIORITY = 25


def drive_sim(procs: list[Proc], channel: str, node_ids: str | None = None,
              duration_s: float = 600.0) -> Proc:
    """``hil drive-sim`` on ``channel`` (status line every 0.5 s), once it is running, at
    SCHED_FIFO :data:`DRIVE_SIM_RT_PRIORITY` where permitted (the guest runs as root)."""
    args = ["drive-sim", "--interface", "socketcan",
            "--channel", channel, "--vehicle", VEHICLE, "--duration", f"{duration_s:g}",
            "--status-period", "0.5"]
    if node_ids:
        args += ["--node-ids", node_ids]
    p = Proc(args, f"drive-sim {channel} {node_ids or ''}")
    procs.append(p)
    with contextlib.suppress(PermissionError):   # where permitted (the guest is root)
        os.sched_setscheduler(p.p.pid, os.SCHED_FIFO, os.sched_param(DRIVE_SIM_RT_PRIORITY))
    if os.geteuid() == 0:   # in the guest: it must have taken
        assert os.sched_getscheduler(p.p.pid) == os.SCHED_FIFO, f"{p.name}: not at SCHED_FIFO"
    p.wait_line(r"^drive-sim: ", START_TIMEOUT_S)
    return p


def wait_driving(sim: Proc, side: str, timeout_s: float, bench: Proc, since: int = 0) -> None:
    """Until the simulator's status line shows drive ``side`` ("L"/"R") turning, in its
    lines from index ``since`` on (a simulator shared by the tests of a class printed
    earlier tests' driving before); fails at once when ``bench`` ends first."""
    rx = re.compile(rf"\b{side}\[\d+\] CLOSED_LOOP_CONTROL \S+ vel=([+-][\d.]+)t/s")
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if bench.p.poll() is not None:
            pytest.fail(f"hil bench ended (exit {bench.p.returncode}) before drive {side} "
                        f"drove: {bench.stderr()[-1500:]} {bench.lines[-8:]}")
        for line in sim.lines[since:]:
            m = rx.search(line)
            if m and abs(float(m.group(1))) > DRIVING_TURNS_S:
                return
        time.sleep(0.1)
    pytest.fail(f"{sim.name}: drive {side} never drove within {timeout_s:g} s "
                f"(last: {sim.lines[-2:]})")


def bench(procs: list[Proc], scenarios: list[str], out: Path, channel: str = "vcan0") -> Proc:
    args = ["bench", *[str(VM / s) for s in scenarios],
            "--vehicle", VEHICLE, "--interface", "socketcan", "--channel", channel,
            "--bench-config", str(VM / "bench_vm.yaml"), "--wheels-lifted", "--no-trace",
            "--rt-priority", "20", "--out", str(out)]
    p = Proc(args, "hil bench")
    procs.append(p)
    return p


def finish(p: Proc, timeout_s: float = BENCH_TIMEOUT_S) -> tuple[int, str]:
    try:
        p.p.wait(timeout_s)
    except subprocess.TimeoutExpired:
        p.stop(signal.SIGINT)
        pytest.fail(f"{p.name} did not finish within {timeout_s:g} s")
    return p.p.returncode, p.stderr()


def keep(path: Path, name: str) -> None:
    """Copy ``path`` to the lane's artifacts (when the lane gave a folder)."""
    dest = os.environ.get("QOLO_VM_ARTIFACTS")
    if dest and path.exists():
        target = Path(dest) / name
        if path.is_dir():
            shutil.copytree(path, target, dirs_exist_ok=True)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)


# -- reading results -------------------------------------------------------------------------
def report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


def checks(scn: dict) -> dict[str, dict]:
    return {c["name"]: c for c in scn["checks"]}


def scenario_dir(out: Path, scn: dict) -> Path:
    dirs = [d for d in out.iterdir() if d.is_dir() and d.name.endswith(scn["name"])]
    assert len(dirs) == 1, (scn["name"], list(out.iterdir()))
    return dirs[0]


def columns(folder: Path) -> np.ndarray:
    return np.genfromtxt(folder / "signals.csv", delimiter=",", names=True, dtype=None,
                         encoding="utf-8")


def assert_witnessed(ours: list[can.Message], witness: Capture, what: str) -> None:
    """Every frame of ``ours`` is in candump's capture, same id, flags and bytes, in order
    per id; a frame missing fails unless candump counted it as dropped (then it is
    reported: the witness cannot prove it either way). What the comparison found goes to
    the lane's artifacts (witness.jsonl)."""
    c = compare(ours, witness)
    record = {"what": what, "ours": c.ours, "witnessed": len(witness.frames),
              "witness_dropped": c.witness_dropped, "drop_reports": witness.drops,
              "absent": len(c.absent), "reordered": len(c.reordered),
              "inversions_between_senders": c.inversions, "device_drops": c.device_drops}
    folder = os.environ.get("QOLO_VM_ARTIFACTS")
    if folder:
        with open(os.path.join(folder, "witness.jsonl"), "a", encoding="utf-8") as f:
            f.write(json.dumps({"test": _log_dir().name, **record}) + "\n")
    verdict = c.verdict(what)
    assert verdict is None, verdict
    note = c.note(what)
    if note:
        warnings.warn(note, stacklevel=2)


def from_drive(m: can.Message) -> bool:
    """Sent by a drive (heartbeat, encoder estimates), by the protocol's ids. The log's
    ``is_rx`` cannot tell on vcan: python-can marks every frame created on the local host
    (another socket's too, SocketCAN's MSG_DONTROUTE) as not received."""
    _, cmd = oc.split_id(m.arbitration_id)
    return not m.is_remote_frame and cmd in (oc.CMD_HEARTBEAT, oc.CMD_GET_ENCODER_ESTIMATES)


def host_cmds(frames: list[can.Message], node: int) -> list[object]:
    out: list[object] = []
    for m in frames:
        n, cmd = oc.split_id(m.arbitration_id)
        if n == node and cmd in HOST_CMDS and not m.is_remote_frame:
            out.append(oc.decode(cmd, bytes(m.data)))
    return out


def heartbeats(frames: list[can.Message], node: int) -> list[oc.Heartbeat]:
    hb_id = oc.arbitration_id(node, oc.CMD_HEARTBEAT)
    return [b for m in frames if m.arbitration_id == hb_id and not m.is_remote_frame
            and isinstance(b := oc.decode(oc.CMD_HEARTBEAT, bytes(m.data)), oc.Heartbeat)]


def assert_stopped(last_two: list[object], what: str) -> None:
    """The last two host commands: Set_Input_Vel 0, then Set_Axis_State IDLE."""
    assert len(last_two) == 2, what
    vel, state = last_two
    assert isinstance(vel, oc.SetInputVel) and vel.vel_turns_s == 0.0, (what, vel)
    assert isinstance(state, oc.SetAxisState), (what, state)
    assert state.requested_state == oc.AxisState.IDLE, (what, state)


def assert_safety_checks_pass(scn: dict, stderr: str) -> None:
    failed = {n for n, c in checks(scn).items() if c["verdict"] != "pass"}
    assert failed <= BENCH_LOOP_TIMING, (scn["name"], failed, stderr[-2000:])


def assert_safe_stop_after_fault(scn: dict, side: str, stderr: str) -> None:
    """The fault was caught and the controller made its controlled stop."""
    c = checks(scn)
    assert c["bench.drive_fault"]["verdict"] == "fail", c["bench.drive_fault"]
    node = 1 if side == "right" else 0
    assert f"{side}, " in c["bench.drive_fault"]["detail"], c["bench.drive_fault"]
    assert f"node {node}" in c["bench.drive_fault"]["detail"], c["bench.drive_fault"]
    # stop.fault's bound is wall-clock (|v|/a_emergency + T): a late tick of the emulated
    # loop can break it while the ramp is right; the ramp is judged in motion ticks by
    # assert_stop_reached_zero, and this check must at least have seen the stop done
    assert c["stop.fault"]["verdict"] == "pass" or "done after" in c["stop.fault"]["detail"], (
        c["stop.fault"], stderr[-2000:])
    for name in ("speed.v_max", "gate.v_ref", "interlock.start"):
        assert c[name]["verdict"] == "pass", c[name]
    assert scn["bench"]["ended"]["reason"] == "drive fault", scn["bench"]["ended"]


def assert_stop_reached_zero(folder: Path) -> None:
    """After the latch, the command ramps to zero at the emergency deceleration, counted in
    motion ticks (rows of signals.csv: independent of how late the emulated loop ran
    them), and stays there."""
    cols = columns(folder)
    latched = cols["fault_latched"].astype(float) > 0
    assert latched.any(), "no fault latched"
    i = int(np.argmax(latched))
    v = cols["v_cmd_mps"].astype(float)
    assert v[:i].max() > 0.8 * SCALE * V_MAX_MPS, "it was not driving before the fault"
    zero = np.flatnonzero(v[i:] == 0.0)
    assert zero.size, "the command never reached zero after the fault"
    bound = math.ceil(abs(v[i - 1]) / (A_EMERGENCY_MPS2 * T_S)) + 1
    assert int(zero[0]) <= bound, f"{int(zero[0])} ticks to zero, bound {bound}"
    assert np.all(v[i + int(zero[0]):] == 0.0), "the command left zero after the stop"


def assert_release_ramp_in_ticks(folder: Path) -> None:
    """After the bar's release, the command ramps to zero at the bench's scaled a_max,
    counted in observed motion ticks (process mode's rows: one a tick the program ran),
    within the release's intent tick and one tick more, and stays there."""
    cols = columns(folder)
    active = cols["intent_active"].astype(float) > 0.5
    v = cols["v_cmd_mps"].astype(float)
    rel = np.flatnonzero(active[:-1] & ~active[1:]) + 1
    assert rel.size, "no release of the bar in the run"
    i = int(rel[-1])
    zero = np.flatnonzero(v[i:] == 0.0)
    assert zero.size, "the command never reached zero after the release"
    bound = math.ceil(abs(v[i - 1]) / (SCALE * A_MAX_MPS2 * T_S)) + INTENT_TICKS + 1
    assert int(zero[0]) <= bound, f"{int(zero[0])} ticks to zero after the release, bound {bound}"
    assert np.all(v[i + int(zero[0]):] == 0.0), "the command left zero after the stop"


# -- 1. forward and backward, witnessed by candump; 5. the program as its own process ----------
#: judged from the bus in process mode and machine-dependent here: a tick the emulated
#: program overran has no frames (cycle.frames), or its two sends far apart
#: (cycle.send_spread); and stop.release's bound is wall-clock
#: time, which a tick the emulated program lost lengthens while its ramp is right (it
#: failed once by 0.09 s on a loaded host): the ramp is judged in observed ticks by
#: assert_release_ramp_in_ticks. The drives' tracking and response lag
#: (bench.tracking/latency.*) follow how fast the emulator runs the drive simulator: on a
#: host slower by a third (2026-12-24, parallel pass 394 s) it tracked 86.8 % of the
#: steady rows; the host's tests/hil/run/test_process_bench.py requires them. Reported,
#: not pass criteria.
PROCESS_TIMING_CHECKS = BENCH_LOOP_TIMING | {
    "cycle.frames", "cycle.send_spread", "stop.release"} | {
    f"bench.{what}.{side}" for what in ("tracking", "latency") for side in ("left", "right")}


@pytest.fixture(scope="class")
def vcan0_drives() -> Iterator[Proc]:
    """One ``hil drive-sim`` (both drives) on vcan0 for the tests of a class: one simulator
    serving several benches in turn. Each test brings the drives up and stops them (zero,
    IDLE) itself, and checks both in its own capture."""
    started: list[Proc] = []
    sim = drive_sim(started, "vcan0", duration_s=3600.0)
    yield sim
    for p in started:
        p.stop(signal.SIGKILL)


class TestOnTheSameDrives:
    """The bench forward and backward, then the kernel's netem dropping every frame,
    against one drive simulator (the other tests kill or cut off theirs)."""

    def test_bench_forward_backward_witnessed_by_candump(
            self, tmp_path: Path, procs: list[Proc], candump: Callable[..., Candump],
            vcan0_drives: Proc) -> None:
        dump = candump("vcan0")
        assert vcan0_drives.p.poll() is None, "the class's drive-sim ended"
        out = tmp_path / "out"
        rc, stderr = finish(bench(procs, ["forward.yaml", "backward.yaml"], out))
        witness = dump.stop()
        keep(out, "bench_fwd_back")
        keep(dump.path, "bench_fwd_back/candump.log")
        assert rc in (0, 1), stderr[-2000:]
        scns = {s["name"]: s for s in report(out)["scenarios"]}
        assert set(scns) == {"forward", "backward"}, scns.keys()
        for scn in scns.values():
            assert_safety_checks_pass(scn, stderr)
            assert scn["bench"]["ended"]["reason"] == "completed"
        fwd = columns(scenario_dir(out, scns["forward"]))["v_cmd_mps"].astype(float)
        assert fwd.max() >= 0.9 * SCALE * V_MAX_MPS and fwd.max() <= SCALE * V_MAX_MPS + 1e-9
        assert fwd.min() >= 0.0
        back = columns(scenario_dir(out, scns["backward"]))
        v = back["v_cmd_mps"].astype(float)
        assert v.min() < -0.5 * SCALE * V_BACK_MAX_MPS, "it never reversed"
        assert v.min() >= -SCALE * V_BACK_MAX_MPS - 1e-9
        gate = back["backward_gate"].astype(float)
        assert np.all(v[gate == 0] >= 0.0), "negative v with the backward gate closed"
        # the independent witness: candump saw every frame of our log, in order
        assert len(witness.frames) > 500
        for scn in scns.values():
            ours = list(can.LogReader(scenario_dir(out, scn) / "can.blf"))
            tx = [m for m in ours if not from_drive(m)]
            rx = [m for m in ours if from_drive(m)]
            assert len(tx) > 200 and len(rx) > 50, (scn["name"], len(tx), len(rx))
            assert_witnessed(tx, witness, f"{scn['name']}: sent by the bench")
            assert_witnessed(rx, witness, f"{scn['name']}: received from the drives")
            for node in (0, 1):
                assert_stopped(host_cmds(tx, node)[-2:], f"{scn['name']} node {node} (our log)")
        for node in (0, 1):
            assert_stopped(host_cmds(witness.frames, node)[-2:], f"node {node} (candump)")
            assert heartbeats(witness.frames, node)[-1].axis_state == oc.AxisState.IDLE

    def test_kernel_netem_loss_stops_safely(self, tmp_path: Path, procs: list[Proc],
                                            candump: Callable[..., Candump],
                                            vcan0_drives: Proc) -> None:
        """Last of the class: its drives end IDLE with their watchdog's error."""
        dump = candump("vcan0")
        sim = vcan0_drives
        assert sim.p.poll() is None, "the class's drive-sim ended"
        out = tmp_path / "out"
        since = len(sim.lines)     # this bench's driving, not the earlier tests'
        b = bench(procs, ["lean_long.yaml"], out)
        wait_driving(sim, "R", BENCH_TIMEOUT_S, b, since)
        subprocess.run(["tc", "qdisc", "add", "dev", "vcan0", "root", "netem", "loss", "100%"],
                       check=True, timeout=10)
        try:
            time.sleep(OUTAGE_S)
        finally:
            subprocess.run(["tc", "qdisc", "del", "dev", "vcan0", "root"], check=True, timeout=10)
        rc, stderr = finish(b)
        time.sleep(0.5)       # heartbeats after the bench ended
        witness = dump.stop()
        keep(out, "netem_loss")
        keep(dump.path, "netem_loss/candump.log")
        assert rc == 1, stderr[-2000:]
        scn = report(out)["scenarios"][0]
        c = checks(scn)
        assert c["bench.drive_fault"]["verdict"] == "fail", c["bench.drive_fault"]
        assert "missing" in c["bench.drive_fault"]["detail"], c["bench.drive_fault"]
        assert c["stop.fault"]["verdict"] == "pass", (c["stop.fault"], stderr[-2000:])
        assert_stop_reached_zero(scenario_dir(out, scn))
        # the controller's stop frames were lost with everything else: each drive stopped by
        # its own command watchdog (IDLE with WATCHDOG_TIMER_EXPIRED once the bus is back)
        for node in (0, 1):
            hb = heartbeats(witness.frames, node)[-1]
            assert hb.axis_state == oc.AxisState.IDLE, hb
            assert hb.axis_error & int(oc.AxisError.WATCHDOG_TIMER_EXPIRED), hb


# -- 2. a drive killed mid-run ----------------------------------------------------------------
def test_bench_drive_killed_mid_run_stops_safely(tmp_path: Path, procs: list[Proc],
                                                 candump: Callable[..., Candump]) -> None:
    dump = candump("vcan0")
    drive_sim(procs, "vcan0", node_ids="0,40")           # the left drive
    right = drive_sim(procs, "vcan0", node_ids="41,1")   # the right drive
    out = tmp_path / "out"
    b = bench(procs, ["lean_long.yaml"], out)
    wait_driving(right, "R", BENCH_TIMEOUT_S, b)
    right.p.kill()
    rc, stderr = finish(b)
    witness = dump.stop()
    keep(out, "drive_killed")
    keep(dump.path, "drive_killed/candump.log")
    assert rc == 1, stderr[-2000:]
    scn = report(out)["scenarios"][0]
    assert_safe_stop_after_fault(scn, "right", stderr)
    c = checks(scn)
    assert c["bench.alive.right"]["verdict"] == "fail" and c["bench.alive.left"]["verdict"] == "pass"
    assert c["bench.stop.left"]["verdict"] == "pass", c["bench.stop.left"]
    assert_stop_reached_zero(scenario_dir(out, scn))
    assert_stopped(host_cmds(witness.frames, 0)[-2:], "left (candump)")
    assert heartbeats(witness.frames, 0)[-1].axis_state == oc.AxisState.IDLE


# -- 3. faults injected by the kernel ---------------------------------------------------------
def _cangw(*args: str) -> None:
    r = subprocess.run(["cangw", *args], capture_output=True, text=True, timeout=10,
                       check=False)
    # cangw's exit status is not meaningful for -A/-D (it returns the netlink length);
    # the route table is checked with -L instead
    assert "error" not in (r.stdout + r.stderr).lower(), (args, r.stdout, r.stderr)


def _routes() -> str:
    return subprocess.run(["cangw", "-L"], capture_output=True, text=True, timeout=10,
                          check=False).stdout


NODE0 = ("-f", "000:7E0")   # ids of node 0 (0x000-0x01F)
NODE1 = ("-f", "020:7E0")   # ids of node 1 (0x020-0x03F)


@pytest.fixture
def gateway() -> Iterator[None]:
    """vcan0 (bench) <-> vcan1 (drives), routed by the kernel's CAN gateway (with echo:
    vcan delivers a routed frame to local sockets only then)."""
    _cangw("-F")
    _cangw("-A", "-s", "vcan0", "-d", "vcan1", "-e")
    _cangw("-A", "-s", "vcan1", "-d", "vcan0", "-e", *NODE0)
    _cangw("-A", "-s", "vcan1", "-d", "vcan0", "-e", *NODE1)
    assert _routes().count("cangw -A") == 3, _routes()
    yield
    _cangw("-F")


def test_kernel_gateway_drops_the_right_drive_frames(tmp_path: Path, procs: list[Proc],
                                                      gateway: None,
                                                      candump: Callable[..., Candump]) -> None:
    dump = candump("vcan1", "candump_vcan1.log")   # the drives' side
    sim = drive_sim(procs, "vcan1")
    out = tmp_path / "out"
    b = bench(procs, ["lean_long.yaml"], out, channel="vcan0")
    wait_driving(sim, "R", BENCH_TIMEOUT_S, b)
    _cangw("-D", "-s", "vcan1", "-d", "vcan0", "-e", *NODE1)   # the kernel drops node 1's
    routes = _routes()
    rc, stderr = finish(b)
    witness = dump.stop()
    keep(out, "cangw_drop")
    keep(dump.path, "cangw_drop/candump_vcan1.log")
    left = [line for line in routes.splitlines() if "cangw -A" in line]
    assert len(left) == 2 and not any("020:" in line for line in left), routes
    assert rc == 1, stderr[-2000:]
    scn = report(out)["scenarios"][0]
    assert_safe_stop_after_fault(scn, "right", stderr)
    assert_stop_reached_zero(scenario_dir(out, scn))
    # the controlled stop still reached both drives through the vcan0 -> vcan1 route, and
    # the right drive (alive, only unheard) went IDLE on it
    for node in (0, 1):
        assert_stopped(host_cmds(witness.frames, node)[-2:], f"node {node} on vcan1 (candump)")
        assert heartbeats(witness.frames, node)[-1].axis_state == oc.AxisState.IDLE


# -- 4. canplayer replays a log that our link reads ---------------------------------------------
def test_canplayer_replay_is_read_by_our_link(tmp_path: Path) -> None:
    """Frames encoded by cantools from the DBC, written in candump's format by python-can,
    put on vcan0 by canplayer: our link's feedback is what the log says."""
    vehicle = load_vehicle(VEHICLE)
    db = cantools.database.load_file(DBC)
    log = tmp_path / "replay.log"
    expect: dict[int, dict[str, float]] = {}
    n = 0
    with can.CanutilsLogWriter(log, channel="vcan0") as w:
        t = 1_000.0
        for k in range(60):   # 60 x (2 heartbeats + 2 encoder estimates), 10 ms apart
            for node in (0, 1):
                state = 1 if k < 20 else 8            # IDLE, then CLOSED_LOOP_CONTROL
                error = 0x20 if (node == 1 and k >= 50) else 0
                hb = db.get_message_by_name(f"Axis{node}_Heartbeat")
                vel = 0.0 if k < 20 else 0.25 * (k - 20) * (1 if node == 0 else -1)
                enc = db.get_message_by_name(f"Axis{node}_Get_Encoder_Estimates")
                for msg, data in (
                        (hb, hb.encode({"Axis_Error": error, "Axis_State": state,
                                        "Procedure_Result": 0, "Trajectory_Done_Flag": 0})),
                        (enc, enc.encode({"Pos_Estimate": 0.1 * k, "Vel_Estimate": vel}))):
                    w.on_message_received(can.Message(
                        timestamp=t, arbitration_id=msg.frame_id, is_extended_id=False,
                        data=data, channel="vcan0"))
                    n += 1
                expect[node] = {"state": state, "error": error, "vel": vel}
            t += 0.01
    bus = can.Bus(interface="socketcan", channel="vcan0")
    link = OdriveCanSimple(bus, vehicle)
    try:
        player = subprocess.Popen(["canplayer", "-I", str(log)], stderr=subprocess.PIPE)
        end = time.monotonic() + 60.0
        while link.counters.rx_frames < n and time.monotonic() < end:
            link.poll(time.monotonic_ns())
            time.sleep(0.005)
        player.wait(30)
        link.poll(time.monotonic_ns())
    finally:
        bus.shutdown()
    keep(log, "canplayer/replay.log")
    assert player.returncode == 0, player.stderr.read() if player.stderr else ""
    c = link.counters
    assert c.rx_frames == n, (c.as_dict(), n)
    assert c.rx_heartbeat == c.rx_feedback == n // 2
    assert c.rx_unknown == c.rx_bad_length == c.rx_bad_value == 0
    for side, node in ((DriveSide.LEFT, 0), (DriveSide.RIGHT, 1)):
        fb = link.feedback(side)
        assert link.axis_state(side) == expect[node]["state"]
        assert fb.error_code == expect[node]["error"]
        turns_per_wheel_rad = link.motor_turns_s(side, 1.0)
        assert fb.wheel_radps == pytest.approx(expect[node]["vel"] / turns_per_wheel_rad,
                                               rel=1e-6)

# -- 5. the program as its own process, after the host's tests ---------------------------------
#: CI's gate (.ci/run): a host file that appears when the host's tests have ended; the lane
#: runs beside the host's wall-clock passes, whose processes left the guest short of CPU,
#: and this test's three real-time processes in the guest (program, drive simulator, the
#: bench's loop) starved in turn: four failures in six fresh-clone runs, each a different
#: process, and one more beside the last pass alone (docs/vm_lane.md)
QUIET_GATE_ENV = "QOLO_VM_QUIET_GATE"
#: how long the test waits for the gate: the host's wall-clock pass and more
QUIET_GATE_TIMEOUT_S = 900.0


@pytest.fixture
def quiet_host(request: pytest.FixtureRequest) -> None:
    """Wait (bounded) for the host's gate file when the lane was given one; without one
    (the lane run alone) there is nothing to wait for."""
    gate = os.environ.get(QUIET_GATE_ENV)
    if not gate:
        return
    deadline = time.monotonic() + QUIET_GATE_TIMEOUT_S
    print(f"waiting for the host's tests to end ({gate})", flush=True)
    # the lane's pytest dumps every thread's stack when a test runs past its
    # faulthandler_timeout (a hang's evidence): the wait is not a hang, so the timer
    # starts again after it
    faulthandler.cancel_dump_traceback_later()
    while not Path(gate).exists():
        assert time.monotonic() < deadline, (
            f"the host's gate {gate} did not appear within {QUIET_GATE_TIMEOUT_S:g} s")
        time.sleep(1.0)
    hang_s = float(request.config.getini("faulthandler_timeout") or 0)
    if hang_s > 0:
        faulthandler.dump_traceback_later(hang_s, exit=False)


def test_bench_drives_the_program_as_its_own_process(
        quiet_host: None, tmp_path: Path, procs: list[Proc],
        candump: Callable[..., Candump]) -> None:
    """Last of the lane (its three real-time processes need the guest's CPU): after the
    host's tests, when CI gives the gate (:func:`quiet_host`), on drives of its own."""
    sim = drive_sim(procs, "vcan0")
    dump = candump("vcan0")
    assert sim.p.poll() is None, "its drive-sim ended"
    out = tmp_path / "out"
    args = ["bench", str(VM / "process_forward.yaml"),
            "--dut", "process", "--vehicle", VEHICLE, "--interface", "socketcan",
            "--channel", "vcan0", "--bench-config", str(VM / "bench_vm.yaml"),
            "--wheels-lifted", "--no-trace", "--out", str(out)]
    b = Proc(args, "hil bench --dut process")
    procs.append(b)
    rc, stderr = finish(b, 2 * BENCH_TIMEOUT_S)   # the program's Python start-up too
    witness = dump.stop()
    keep(out, "bench_process")
    keep(dump.path, "bench_process/candump.log")
    assert rc in (0, 1), stderr[-2000:]
    rep = report(out)
    assert rep["meta"]["dut"] == "process"
    (scn,) = rep["scenarios"]
    c = checks(scn)
    failed = {n: x["detail"] for n, x in c.items()
              if x["verdict"] == "fail" and n not in PROCESS_TIMING_CHECKS}
    assert not failed, (failed, stderr[-2000:])
    assert (rc == 0) == (scn["verdict"] == "pass")
    assert scn["metrics"]["dut"]["exit_code"] == 0          # SIGTERM: its controlled stop
    assert scn["bench"]["dut"] == "process" and "fallback_stop" not in scn["bench"]
    for side in ("left", "right"):
        for name in ("bench.startup", "bench.stop_sequence", "bench.alive", "bench.tracking"):
            assert c[f"{name}.{side}"]["verdict"] == "pass", c[f"{name}.{side}"]
    for name in ("speed.v_max", "interlock.start", "bench.completed"):
        assert c[name]["verdict"] == "pass", c[name]
    assert c["stop.release"]["verdict"] == "pass" or "done after" in c["stop.release"][
        "detail"], c["stop.release"]
    assert_release_ramp_in_ticks(scenario_dir(out, scn))
    # the command the program sent, decoded from its status frames: forward, in bounds
    v = columns(scenario_dir(out, scn))["v_cmd_mps"].astype(float)
    assert 0.5 * SCALE * V_MAX_MPS <= v.max() <= SCALE * V_MAX_MPS + 1e-6, v.max()
    assert v.min() >= -1e-9
    # the independent witness: every frame of the bench's log, in order, and the stop
    ours = list(can.LogReader(scenario_dir(out, scn) / "can.blf"))
    assert len(ours) > 300, len(ours)
    assert_witnessed(ours, witness, "process mode: the bench's CAN log")
    for node in (0, 1):
        assert_stopped(host_cmds(witness.frames, node)[-2:], f"node {node} (candump)")
        assert heartbeats(witness.frames, node)[-1].axis_state == oc.AxisState.IDLE
