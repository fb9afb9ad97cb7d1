"""``hil drive-sim`` as its own process on ``udp_multicast``; this process is the controller.

A fresh multicast group per run keeps concurrent test runs apart. udp_multicast
always loops a process's own frames back to it, so this side filters by
direction: only Heartbeat and (non-RTR) Get_Encoder_Estimates frames come from
a drive; everything else it receives is its own echo.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import can
import pytest

from firmware_bridge.can.odrive import codec as oc
from tests.support.can_env import udp_multicast_unusable, unique_udp_group
from tests.support.processes import end, make_realtime, realtime_here, start

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

NODES = (5, 6)                        # not the vehicle file's ids: no crosstalk
VEL = {5: 2.0, 6: -3.0}               # motor turns/s
START_TIMEOUT_S = 20.0
DRIVE_S = 2.0
#: SCHED_FIFO for the simulator and for the test's command loop, where permitted: the
#: drives' watchdog (qolo.yaml command_watchdog_s, 0.1 s) idles an axis fed late, which
#: on a loaded machine a loop at normal priority can be (scripts/stress-wallclock)
RT_PRIORITY = 20


@pytest.fixture
def sim() -> Iterator[tuple[subprocess.Popen[str], can.BusABC]]:
    group = unique_udp_group(0x5146)
    why = udp_multicast_unusable(group)
    if why is not None:
        pytest.skip(f"udp_multicast unusable on this machine: {why}")
    bus = can.Bus(interface="udp_multicast", channel=group)
    # ``hil.cli.drive_sim``'s own entry point runs the same ``drive-sim`` subparser as
    # ``hil`` but does not import the other subcommands (built concurrently).
    proc = start(
        [sys.executable, "-m", "hil.cli.drive_sim", "drive-sim", "--interface", "udp_multicast",
         "--channel", group, "--vehicle", "qolo", "--node-ids", f"{NODES[0]},{NODES[1]}",
         "--status-period", "0.25", "--duration", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    make_realtime(proc.pid, RT_PRIORITY)
    try:
        yield proc, bus
    finally:
        end(proc, signal.SIGKILL)
        bus.shutdown()


def _send(bus: can.BusABC, node: int, msg: oc.OdriveMessage) -> None:
    cmd, data = oc.encode(msg)
    bus.send(can.Message(arbitration_id=oc.arbitration_id(node, cmd), is_extended_id=False,
                         data=data))


class Seen:
    """What the drives sent, own echoes filtered out."""

    def __init__(self) -> None:
        self.hb: dict[int, oc.Heartbeat] = {}
        self.vel: dict[int, float] = {}
        self.echoes = 0

    def drain(self, bus: can.BusABC) -> None:
        while (m := bus.recv(0)) is not None:
            node, cmd = oc.split_id(m.arbitration_id)
            if m.is_remote_frame or node not in NODES or cmd not in (
                    oc.CMD_HEARTBEAT, oc.CMD_GET_ENCODER_ESTIMATES):
                self.echoes += 1
                continue
            if cmd == oc.CMD_HEARTBEAT:
                self.hb[node] = oc.decode(cmd, bytes(m.data))  # type: ignore[assignment]
            else:
                self.vel[node] = oc.unpack_ff(bytes(m.data))[1]


def _wait(cond: object, bus: can.BusABC, seen: Seen, timeout_s: float,
          each: object = None, proc: subprocess.Popen[str] | None = None) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc is not None and proc.poll() is not None:
            return False
        if callable(each):
            each()
        seen.drain(bus)
        if callable(cond) and cond():
            return True
        time.sleep(0.01)
    return False


def test_drive_sim_process_over_udp_multicast(
        sim: tuple[subprocess.Popen[str], can.BusABC]) -> None:
    proc, bus = sim
    seen = Seen()
    closed = int(oc.AxisState.CLOSED_LOOP_CONTROL)
    if not _wait(lambda: set(seen.hb) == set(NODES), bus, seen, START_TIMEOUT_S, proc=proc):
        proc.kill()
        out, err = proc.communicate(timeout=10)
        pytest.fail(f"no heartbeats from the drive-sim process (rc={proc.returncode}): {err}")
    assert all(h.axis_state == oc.AxisState.IDLE for h in seen.hb.values())
    for node in NODES:
        _send(bus, node, oc.ClearErrors())
        _send(bus, node, oc.SetControllerMode(int(oc.ControlMode.VELOCITY_CONTROL),
                                              int(oc.InputMode.PASSTHROUGH)))
        _send(bus, node, oc.SetAxisState(closed))

    def command() -> None:
        for node in NODES:
            _send(bus, node, oc.SetInputVel(VEL[node]))

    def following() -> bool:
        return all(seen.hb[n].axis_state == closed and seen.hb[n].axis_error == 0
                   and abs(seen.vel.get(n, 0.0) - VEL[n]) < 0.02 for n in NODES)

    with realtime_here(RT_PRIORITY):   # the commands every 10 ms, well within the watchdog
        assert _wait(following, bus, seen, 5.0, command), f"heartbeats {seen.hb}, vel {seen.vel}"
        assert seen.echoes > 0          # udp_multicast delivered our own frames; filtered
        # a few seconds of driving: the drives stay in closed loop and keep following
        assert not _wait(lambda: not following(), bus, seen, DRIVE_S, command, proc), \
            f"lost closed loop or tracking: heartbeats {seen.hb}, vel {seen.vel}"
    assert proc.poll() is None
    # stop commanding: the drive's own watchdog idles both axes
    assert _wait(lambda: all(seen.hb[n].axis_error == oc.AxisError.WATCHDOG_TIMER_EXPIRED
                             and seen.hb[n].axis_state == oc.AxisState.IDLE for n in NODES),
                 bus, seen, 2.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "drive-sim t=" in out and "CLOSED_LOOP_CONTROL" in out and "stopped" in out
