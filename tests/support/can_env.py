"""What the CAN interfaces of this machine can do, for tests that skip with a reason.

Shared by the contract tests (link, bench, drive simulator process): every
check returns None when the interface works, else the reason it does not.
"""

from __future__ import annotations

import os
import random
import socket
import threading
import time

import can
import pytest

from firmware_bridge.can.odrive import codec as oc

#: the host's commands to a drive (what a listener collects per node)
HOST_CMDS = (oc.CMD_SET_INPUT_VEL, oc.CMD_SET_AXIS_STATE)
#: ``python -c DRIVE_SIM_LAUNCH PORT drive-sim ...``: ``hil drive-sim`` has no port option,
#: so this launcher sets the udp_multicast bus's default port first (python-can binds
#: the wildcard address: every group on one port hears the others)
DRIVE_SIM_LAUNCH = ("import sys, can.interfaces.udp_multicast.bus as b; "
                    "f = b.UdpMulticastBus.__init__; "
                    "f.__defaults__ = (f.__defaults__[0], int(sys.argv[1]), *f.__defaults__[2:]); "
                    "from hil.cli.drive_sim import main; sys.exit(main(sys.argv[2:]))")


def vcan0_unusable() -> str | None:
    """None if SocketCAN's ``vcan0`` can be opened, else why not (no AF_CAN, no vcan0)."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as err:
        return f"the kernel has no AF_CAN: {err}"
    try:
        s.bind(("vcan0",))
    except OSError as err:
        return f"no vcan0 interface (modprobe vcan; ip link add dev vcan0 type vcan): {err}"
    finally:
        s.close()
    return None


def unique_udp_group(tag: int) -> str:
    """An IPv6 multicast group of this process and moment (``tag`` tells the tests apart)."""
    return f"ff15::{tag:x}:{os.getpid() & 0xFFFF:x}:{time.monotonic_ns() & 0xFFFF:x}"


def udp_bus_or_skip(tag: int) -> tuple[str, int]:
    """A multicast group of its own (:func:`unique_udp_group`) and a random port for a
    cross-process test; the test is skipped, with the reason, when they do not work."""
    group, port = unique_udp_group(tag), random.randint(20_000, 60_000)
    why = udp_multicast_unusable(group, port)
    if why is not None:
        pytest.skip(f"udp_multicast unusable here: {why}")
    return group, port


def udp_multicast_unusable(group: str, port: int | None = None) -> str | None:
    """None if a frame sent on ``group`` (and ``port``, else python-can's default) loops
    back to a second bus, else why not."""
    kw = {} if port is None else {"port": port}
    try:
        with can.Bus(interface="udp_multicast", channel=group, **kw) as a, \
                can.Bus(interface="udp_multicast", channel=group, **kw) as b:
            a.send(can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01"))
            return None if b.recv(2.0) is not None else "no frame looped back"
    except (can.CanError, OSError) as err:
        return f"{type(err).__name__}: {err}"


class FrameListener:
    """Every frame on a bus, in a thread: the witness beside a bench's own CAN log."""

    def __init__(self, channel: str, port: int, interface: str = "udp_multicast") -> None:
        self.bus = can.Bus(interface=interface, channel=channel, port=port)
        self.frames: list[can.Message] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            m = self.bus.recv(0.05)
            if m is not None:
                self.frames.append(m)

    def host_cmds(self, node: int) -> list[tuple[int, object]]:
        """(command id, decoded body) of every host command to drive ``node``, in order."""
        out: list[tuple[int, object]] = []
        for m in list(self.frames):
            n, cmd = oc.split_id(m.arbitration_id)
            if n == node and cmd in HOST_CMDS and not m.is_remote_frame:
                out.append((cmd, oc.decode(cmd, bytes(m.data))))
        return out

    def wait_driving(self, node: int, timeout_s: float) -> bool:
        """Until a Set_Input_Vel above 1 turn/s to ``node`` is seen (False on timeout)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(isinstance(b, oc.SetInputVel) and abs(b.vel_turns_s) > 1.0
                   for _, b in self.host_cmds(node)):
                return True
            time.sleep(0.05)
        return False

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.bus.shutdown()
