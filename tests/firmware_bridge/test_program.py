"""``qolo-controller`` as its own process on udp_multicast, with simulated drives in a
``hil drive-sim`` process and neutral samples sent to its injection port: READY after
neutral, a clean stop on SIGTERM with zero + IDLE as the last drive commands, status
frames decoded with cantools, and the exit codes for bad input and a missing drive."""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.status import STATUS_FRAME_ID, load_status_dbc
from tests.support.can_env import udp_multicast_unusable, unique_udp_group
from tests.support.processes import end, start

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

VEHICLE = "scenarios/process/vehicles/qolo_process.yaml"
PROFILE = "scenarios/process/vehicles/qolo_nominal.yaml"
N_CHANNELS = 7
IDLE = int(oc.AxisState.IDLE)
DB = load_status_dbc()
#: generous sanity bounds for a loaded CI machine (not timing checks)
READY_WITHIN_S = 30.0
EXIT_WITHIN_S = 20.0
DRAIN_AFTER_EXIT_S = 1.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: SCHED_FIFO for the controller and the simulators, where permitted: on a shared CI box
#: a process starved for 200 ms is a (correctly) detected feedback loss
RT_PRIORITY = 20


#: the udp_multicast port of the current test (python-can's default port is shared by
#: every group on the host: another run's frames would reach us); set by ``group``
CAN_PORT = [0]


def spy_bus(group: str) -> can.BusABC:
    return can.Bus(interface="udp_multicast", channel=group, port=CAN_PORT[0])


def controller_cmd(group: str, port: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "firmware_bridge", "--vehicle", VEHICLE, "--profile", PROFILE,
            "--adc", "inject", "--adc-address", f"127.0.0.1:{port}",
            "--interface", "udp_multicast", "--channel", group,
            "--can-option", f"port={CAN_PORT[0]}", "--rt-priority", str(RT_PRIORITY),
            "--no-record", *extra]


class Sender:
    """Samples to the injection port from a process of its own (tests/support/inject_sender.py),
    SCHED_FIFO where permitted; ``stop`` mirrors a thread's event."""

    def __init__(self, port: int, mv: float = 5.0) -> None:
        self.port, self.mv = port, mv
        self.proc: subprocess.Popen[bytes] | None = None
        self.stop = self

    def start(self) -> None:
        self.proc = start([sys.executable, "-m", "tests.support.inject_sender",
                           str(self.port), str(self.mv), str(RT_PRIORITY)],
                          cwd=Path(__file__).resolve().parents[2])

    def set(self) -> None:
        if self.proc is not None:
            end(self.proc, signal.SIGKILL)


@pytest.fixture
def group() -> str:
    g = unique_udp_group(0x12)
    CAN_PORT[0] = random.randint(20_000, 60_000)
    why = udp_multicast_unusable(g)
    if why is not None:
        pytest.skip(f"udp_multicast unusable: {why}")
    return g


def _drive_sim(group: str) -> subprocess.Popen[bytes]:
    p = start([sys.executable, "-m", "hil.cli.main", "drive-sim", "--interface",
               "udp_multicast", "--channel", group, "--vehicle", VEHICLE,
               "--can-option", f"port={CAN_PORT[0]}", "--duration", "60"],
              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        os.sched_setscheduler(p.pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    except (OSError, AttributeError):
        pass
    return p


@pytest.mark.slow
def test_ready_after_neutral_then_sigterm_stops_with_zero_and_idle(group: str) -> None:
    port = free_udp_port()
    sim = _drive_sim(group)
    sender = Sender(port)
    sender.start()
    frames: list[can.Message] = []
    with spy_bus(group) as spy:
        t_end = time.monotonic() + READY_WITHIN_S   # the simulated drives are up first
        while time.monotonic() < t_end:
            msg = spy.recv(0.5)
            if msg is not None and msg.arbitration_id & 0x1F == oc.CMD_HEARTBEAT:
                break
        proc = start(controller_cmd(group, port, "--log-format", "json"),
                     stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
        try:
            states: list[str] = []
            t_end = time.monotonic() + READY_WITHIN_S
            while time.monotonic() < t_end and "READY" not in states:
                msg = spy.recv(0.5)
                if msg is not None and msg.arbitration_id == STATUS_FRAME_ID:
                    states.append(str(DB.decode_message(msg.arbitration_id, msg.data)["State"]))
            if "READY" not in states:
                proc.kill()
                raise AssertionError(f"{sorted(set(states))}: {proc.stderr.read().decode()[-3000:]}"
                                     if proc.stderr else states)
            assert states[0] in ("BOOT", "WAIT_NEUTRAL") and "DRIVING" not in states
            proc.send_signal(signal.SIGTERM)
            t_end = time.monotonic() + EXIT_WITHIN_S
            while proc.poll() is None and time.monotonic() < t_end:
                msg = spy.recv(0.1)
                if msg is not None:
                    frames.append(msg)
            code = proc.wait(timeout=EXIT_WITHIN_S)
            # the program (SCHED_FIFO) can send its last frames and exit before this
            # process has read them: what its socket holds still counts (the simulated
            # drives keep talking, so this reads for a while rather than until quiet)
            t_end = time.monotonic() + DRAIN_AFTER_EXIT_S
            while time.monotonic() < t_end:
                if (msg := spy.recv(0.05)) is not None:
                    frames.append(msg)
            err = proc.stderr.read().decode() if proc.stderr else ""
        finally:
            end(proc, signal.SIGKILL)
            sender.stop.set()
            end(sim)
    assert code == 0, err
    lines = [json.loads(x) for x in err.splitlines() if x.startswith("{")]
    assert len(lines) == len(err.splitlines())           # every line is JSON
    events = [x.get("event") for x in lines]
    assert "transition" in events and events[-1] == "exit"
    ready = [x for x in lines if x.get("event") == "transition" and x["dst"] == "READY"]
    assert ready and ready[0]["src"] == "WAIT_NEUTRAL"
    assert any(x.get("event") == "fault" and x["kind"] == "STOP_REQUESTED" for x in lines)
    # a requested stop is no error: nothing of a normal stop is logged at ERROR
    assert [x["message"] for x in lines if x["level"] == "ERROR"] == []
    rt = next(x for x in lines if x.get("step") == "realtime")   # labelled: key=value
    threads = f"threads={rt['threads']}; " if "threads" in rt else ""   # where FIFO was granted
    assert rt["message"] == (f"real time: sched_fifo={rt['sched_fifo']}; "
                             f"affinity={rt['affinity']}; {threads}mlockall={rt['mlockall']}")
    assert ("threads" in rt) == rt["sched_fifo"].startswith("priority")
    # the host's last command frames to each drive: Set_Input_Vel 0, then IDLE
    for node in (0, 1):
        host = [m for m in frames if m.arbitration_id >> 5 == node
                and m.arbitration_id & 0x1F in (oc.CMD_SET_INPUT_VEL, oc.CMD_SET_AXIS_STATE)]
        assert len(host) >= 2, node
        last, before = host[-1], host[-2]
        assert last.arbitration_id & 0x1F == oc.CMD_SET_AXIS_STATE and last.data[0] == IDLE
        assert before.arbitration_id & 0x1F == oc.CMD_SET_INPUT_VEL
        assert bytes(before.data[:4]) == bytes(4)
    status = [DB.decode_message(m.arbitration_id, m.data) for m in frames
              if m.arbitration_id == STATUS_FRAME_ID]
    assert status and str(status[-1]["State"]) == "FAULT"
    assert str(status[-1]["FaultCause"]) == "STOP_REQUESTED"


def test_a_drive_that_never_comes_up_exits_1_naming_it(group: str) -> None:
    port = free_udp_port()
    sender = Sender(port)
    sender.start()
    try:
        cp = subprocess.run(controller_cmd(group, port), capture_output=True, timeout=60,
                            check=False)
    finally:
        sender.stop.set()
    err = cp.stderr.decode()
    assert cp.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert "drive start-up failed" in last and "left, node 0" in last


def test_a_cia402_drive_refusing_its_configuration_exits_1_naming_it(group: str) -> None:
    # an SDO abort at start-up is a drive that did not come up: exit 1 (systemd's
    # Restart=on-failure, docs/deploy.md), not a program latched in FAULT forever
    port = free_udp_port()
    sim = start([sys.executable, "-m", "hil.cli.main", "drive-sim", "--interface",
                 "udp_multicast", "--channel", group, "--vehicle", "qolo_cia402",
                 "--can-option", f"port={CAN_PORT[0]}", "--duration", "60",
                 "--fault", "sdo_abort@right"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sender = Sender(port)
    sender.start()
    cmd = controller_cmd(group, port)
    cmd[cmd.index("--vehicle") + 1] = "qolo_cia402"
    cmd[cmd.index("--profile") + 1] = "firmware_bridge/vehicles/qolo_cia402_nominal.yaml"
    try:
        cp = subprocess.run(cmd, capture_output=True, timeout=60, check=False)
    finally:
        sender.stop.set()
        end(sim)
    err = cp.stderr.decode()
    assert cp.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert "drive start-up failed" in last and "sdo abort" in last.lower(), last
    assert "6060h" in last and "right" in last, last


@pytest.mark.parametrize(("args", "needle"), [
    (["--profile", "no/such/profile.yaml"], "profile.yaml"),
    (["--vehicle", "no_such_vehicle"], "unknown vehicle"),
    (["--can-option", "bogus_option=1"], "--can-option: bogus_option"),
    (["--adc-address", "nonsense"], "--adc-address"),
    (["--log-format", "xml"], "--log-format"),
    (["--rt-priority", "150"], "--rt-priority"),
    (["--cpu", "4096"], "--cpu"),
])
def test_bad_input_is_one_line_and_exit_2(group: str, args: list[str], needle: str) -> None:
    base = controller_cmd(group, free_udp_port())
    for flag, value in zip(args[::2], args[1::2], strict=True):
        if flag in base:
            base[base.index(flag) + 1] = value
        else:
            base += [flag, value]
    cp = subprocess.run(base, capture_output=True, timeout=60, check=False)
    err = cp.stderr.decode().strip()
    assert cp.returncode == 2, err
    assert _one_error_line(err) and needle in err.splitlines()[-1], err


def _one_error_line(err: str) -> bool:
    """The failure is one line (the last), after at most the start-up log lines."""
    lines = err.strip().splitlines()
    bad = [x for x in lines if " ERROR " in x or x.startswith("qolo-controller: error")]
    return "Traceback" not in err and len(bad) == 1 and bad[0] == lines[-1]


def test_an_injection_port_in_use_is_refused_before_anything_is_sent(group: str) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy, \
            spy_bus(group) as spy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        cp = subprocess.run(controller_cmd(group, port), capture_output=True, timeout=60,
                            check=False)
        err = cp.stderr.decode().strip()
        assert cp.returncode == 2 and "already in use" in err and _one_error_line(err)
        sent = [m for m in iter(lambda: spy.recv(0.2), None)
                if m.arbitration_id == STATUS_FRAME_ID or m.arbitration_id & 0x1F in (
                    oc.CMD_SET_INPUT_VEL, oc.CMD_SET_AXIS_STATE, oc.CMD_CLEAR_ERRORS)]
        assert sent == []   # nothing from the controller reached the bus


def test_no_ads1256_device_fails_at_start_with_one_line(group: str, tmp_path: Path) -> None:
    cmd = controller_cmd(group, free_udp_port())
    cmd[cmd.index("inject")] = "ads1256"
    cp = subprocess.run(cmd, capture_output=True, timeout=60, check=False,
                        env={**os.environ, "PYTHONPATH": str(Path.cwd())})
    err = cp.stderr.decode().strip()
    assert cp.returncode == 1, err
    assert _one_error_line(err) and "ads1256: " in err.splitlines()[-1]


@pytest.mark.slow
def test_sigkill_the_controller_and_the_drives_stop_by_their_own_watchdog(group: str) -> None:
    """Kill -9 mid-run (drives up in closed loop): no stop frames are ever sent, so
    each simulated drive must go IDLE by its own command watchdog; its heartbeat says so
    within command_watchdog_s + heartbeat_period_s (plus a generous sanity margin)."""
    from firmware_bridge.config import load_vehicle

    d = load_vehicle(VEHICLE).drive
    port = free_udp_port()
    sim = _drive_sim(group)
    sender = Sender(port)
    sender.start()
    with spy_bus(group) as spy:
        t_end = time.monotonic() + READY_WITHIN_S
        while time.monotonic() < t_end:
            msg = spy.recv(0.5)
            if msg is not None and msg.arbitration_id & 0x1F == oc.CMD_HEARTBEAT:
                break
        proc = start(controller_cmd(group, port), stderr=subprocess.PIPE,
                     stdout=subprocess.DEVNULL)
        try:
            ready = False   # drives up in closed loop: WAIT_NEUTRAL or READY
            t_end = time.monotonic() + READY_WITHIN_S
            while time.monotonic() < t_end and not ready:
                msg = spy.recv(0.5)
                ready = msg is not None and msg.arbitration_id == STATUS_FRAME_ID and str(
                    DB.decode_message(msg.arbitration_id, msg.data)["State"]) in (
                        "WAIT_NEUTRAL", "READY")
            if not ready:
                proc.kill()
                raise AssertionError(proc.stderr.read().decode()[-2000:] if proc.stderr else "")
            proc.send_signal(signal.SIGKILL)
            proc.wait(10)
            t_kill = time.monotonic()
            last_cmd = t_kill
            idle_at: dict[int, float] = {}
            while time.monotonic() < t_kill + 5.0 and len(idle_at) < 2:
                msg = spy.recv(0.1)
                if msg is None:
                    continue
                node, cmd = msg.arbitration_id >> 5, msg.arbitration_id & 0x1F
                if cmd == oc.CMD_SET_INPUT_VEL:
                    last_cmd = time.monotonic()   # frames in flight at the kill
                if cmd == oc.CMD_SET_AXIS_STATE:
                    raise AssertionError("a dead controller sent Set_Axis_State")
                if cmd == oc.CMD_HEARTBEAT and msg.data[4] == IDLE and node not in idle_at:
                    idle_at[node] = time.monotonic()
        finally:
            end(proc, signal.SIGKILL)
            sender.stop.set()
            end(sim)
    assert proc.returncode == -signal.SIGKILL
    assert set(idle_at) == {0, 1}
    sanity_s = 1.0   # scheduling on a loaded machine; the bound itself is reported below
    for t in idle_at.values():
        assert t - last_cmd <= d.command_watchdog_s + d.heartbeat_period_s + sanity_s


@pytest.mark.slow
def test_a_rider_leaning_at_power_up_is_refused_and_logged(group: str) -> None:
    """The start interlock in the program: leaning (P above p_neutral) from power-up
    keeps it in WAIT_NEUTRAL, with one refusal line in the log, and nothing moves."""
    port = free_udp_port()
    sim = _drive_sim(group)
    sender = Sender(port, mv=1500.0)   # every channel: P = 1500 > p_neutral 700
    sender.start()
    moving = []
    with spy_bus(group) as spy:
        t_end = time.monotonic() + READY_WITHIN_S
        while time.monotonic() < t_end:
            msg = spy.recv(0.5)
            if msg is not None and msg.arbitration_id & 0x1F == oc.CMD_HEARTBEAT:
                break
        proc = start(controller_cmd(group, port, "--log-format", "json"),
                     stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
        try:
            states: list[str] = []
            t_end = time.monotonic() + READY_WITHIN_S
            while time.monotonic() < t_end and states.count("WAIT_NEUTRAL") < 50:
                msg = spy.recv(0.5)
                if msg is None:
                    continue
                if msg.arbitration_id == STATUS_FRAME_ID:
                    states.append(str(DB.decode_message(msg.arbitration_id, msg.data)["State"]))
                elif (msg.arbitration_id & 0x1F == oc.CMD_SET_INPUT_VEL
                      and oc.unpack_ff(bytes(msg.data))[0] != 0.0):   # -0.0 is zero too
                    moving.append(msg)
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=EXIT_WITHIN_S)
            err = proc.stderr.read().decode() if proc.stderr else ""
        finally:
            end(proc, signal.SIGKILL)
            sender.stop.set()
            end(sim)
    assert code == 0, err
    assert states.count("WAIT_NEUTRAL") >= 50 and "READY" not in states
    assert moving == []
    lines = [json.loads(x) for x in err.splitlines()]
    refusals = [x for x in lines if x.get("event") == "interlock_refusal"]
    assert len(refusals) == 1 and refusals[0]["pressure"] >= 700.0
