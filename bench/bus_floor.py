"""python-can ``virtual`` per-frame cost alone: the floor of the simulated bench.

One Set_Input_Vel-sized frame (standard id, DLC 8) sent on one virtual bus and
received on a second one on the same channel, as the rig does (controller bus
and simulator bus); µs per frame (send, recv, both), best of ``repeat`` means.
Measured twice: with our :class:`~firmware_bridge.can.frame.Frame` (what the
rig sends) and with a stock :class:`can.Message` (python-can's own deep copy),
so the share the frame type saves is a figure of the same run. An empty
``recv(0.0)`` (every poll ends with one) is timed too.
"""

from __future__ import annotations

import math
import time
import uuid
from typing import Any

import can

from firmware_bridge.can.frame import Frame
from firmware_bridge.can.odrive import codec as oc


def _cost(tx: can.BusABC, rx: can.BusABC, msg: can.Message, n: int,
          repeat: int) -> dict[str, float]:
    send_us = recv_us = math.inf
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
    return {"send_us": round(send_us, 3), "recv_us": round(recv_us, 3),
            "frame_us": round(send_us + recv_us, 3)}


def _empty_recv_us(rx: can.BusABC, n: int, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            rx.recv(0.0)
        best = min(best, (time.perf_counter_ns() - t0) / n / 1e3)
    return round(best, 3)


def virtual_frame_cost(n: int = 50_000, repeat: int = 5) -> dict[str, Any]:
    """µs per frame of python-can ``virtual`` (send, recv, both) for our ``Frame``
    (top-level keys) and a stock ``can.Message`` (``stock_message``), and µs per
    empty ``recv(0.0)``."""
    channel = f"bench-{uuid.uuid4().hex}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    kw: dict[str, Any] = {"arbitration_id": oc.arbitration_id(1, oc.CMD_SET_INPUT_VEL),
                          "is_extended_id": False, "data": oc.pack_set_input_vel(1.5)}
    try:
        ours = _cost(tx, rx, Frame(**kw), n, repeat)
        stock = _cost(tx, rx, can.Message(**kw), n, repeat)
        empty = _empty_recv_us(rx, n, repeat)
    finally:
        tx.shutdown()
        rx.shutdown()
    return {**ours, "stock_message": stock, "empty_recv_us": empty,
            "frames_timed": n * repeat, "python_can": can.__version__}
