"""python-can ``virtual`` per-frame cost alone: the floor of the simulated bench.

One Set_Input_Vel-sized frame (standard id, DLC 8) sent on one virtual bus and
received on a second one on the same channel, as the rig does (controller bus
and simulator bus); µs per frame (send + recv), best of ``repeat`` mean.
"""

from __future__ import annotations

import math
import time
import uuid
from typing import Any

import can

from firmware_bridge.can import odrive_codec as oc


def virtual_frame_cost(n: int = 50_000, repeat: int = 5) -> dict[str, Any]:
    """µs per frame of python-can ``virtual``: send alone, recv alone, and both."""
    channel = f"bench-{uuid.uuid4().hex}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    msg = can.Message(arbitration_id=oc.arbitration_id(1, oc.CMD_SET_INPUT_VEL),
                      is_extended_id=False, data=oc.pack_set_input_vel(1.5))
    send_us = recv_us = math.inf
    try:
        for _ in range(repeat):
            t0 = time.perf_counter_ns()
            for _ in range(n):
                tx.send(msg)
            t1 = time.perf_counter_ns()
            for _ in range(n):
                rx.recv(0.0)
            t2 = time.perf_counter_ns()
            send_us = min(send_us, (t1 - t0) / n / 1e3)
            recv_us = min(recv_us, (t2 - t1) / n / 1e3)
        assert rx.recv(0.0) is None
    finally:
        tx.shutdown()
        rx.shutdown()
    return {"send_us": round(send_us, 3), "recv_us": round(recv_us, 3),
            "frame_us": round(send_us + recv_us, 3), "frames_timed": n * repeat,
            "python_can": can.__version__}
