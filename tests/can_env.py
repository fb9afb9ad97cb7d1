"""What the CAN interfaces of this machine can do, for tests that skip with a reason.

Shared by the contract tests (link, bench, drive simulator process): every
check returns None when the interface works, else the reason it does not.
"""

from __future__ import annotations

import os
import socket
import time

import can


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


def udp_multicast_unusable(group: str) -> str | None:
    """None if a frame sent on ``group`` loops back to a second bus, else why not."""
    try:
        with can.Bus(interface="udp_multicast", channel=group) as a, \
                can.Bus(interface="udp_multicast", channel=group) as b:
            a.send(can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01"))
            return None if b.recv(2.0) is not None else "no frame looped back"
    except (can.CanError, OSError) as err:
        return f"{type(err).__name__}: {err}"
