"""Fuzz the controller's CAN receive path: random frames never raise, all are counted."""

from __future__ import annotations

import math
import random
import uuid

import can

from firmware_bridge.can.odrive import OdriveCanSimple
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.protocol import DriveSide
from firmware_bridge.config import load_vehicle

VEHICLE = load_vehicle("qolo")
N_FRAMES = 100_000
KNOWN_CMDS = sorted(oc.DLC)


def random_frames(rng: random.Random, n: int) -> list[can.Message]:
    """Random ids (0..0x7FF, ~30 % near our nodes' known commands, some extended),
    lengths 0..8 (wrong ones for known commands included), payloads, RTR and
    error frames."""
    frames = []
    for _ in range(n):
        kind = rng.random()
        length = rng.randint(0, 8)
        data = rng.randbytes(length)
        if kind < 0.05:
            frames.append(can.Message(arbitration_id=rng.getrandbits(29), is_error_frame=True,
                                      data=data))
        elif kind < 0.12:
            frames.append(can.Message(arbitration_id=rng.getrandbits(29), is_extended_id=True,
                                      data=data))
        elif kind < 0.20:
            frames.append(can.Message(arbitration_id=rng.randint(0, 0x7FF), is_extended_id=False,
                                      is_remote_frame=True, dlc=length))
        elif kind < 0.50:
            node = rng.choice((0, 1, rng.randint(0, 63)))
            cmd = rng.choice(KNOWN_CMDS)
            if rng.random() < 0.5:
                data = rng.randbytes(oc.DLC[cmd])
            frames.append(can.Message(arbitration_id=oc.arbitration_id(node, cmd),
                                      is_extended_id=False, data=data))
        else:
            frames.append(can.Message(arbitration_id=rng.randint(0, 0x7FF),
                                      is_extended_id=False, data=data))
    return frames


def test_fuzz_frame_handler_100k() -> None:
    bus = can.Bus(interface="virtual", channel=f"fuzz-{uuid.uuid4().hex}")
    proto = OdriveCanSimple(bus, VEHICLE)
    frames = random_frames(random.Random(20260101), N_FRAMES)
    for i, msg in enumerate(frames):
        proto.handle_frame(msg, i)
    c = proto.counters
    assert c.rx_frames == N_FRAMES == c.rx_classified()
    for name in ("rx_heartbeat", "rx_feedback", "rx_unknown", "rx_bad_length", "rx_bad_value",
                 "rx_error_frames", "rx_remote", "rx_foreign"):
        assert getattr(c, name) > 0, name          # every class was exercised
    for side in DriveSide:
        assert math.isfinite(proto.feedback(side).wheel_radps)
    bus.shutdown()


def test_fuzz_through_a_virtual_bus() -> None:
    channel = f"fuzz-{uuid.uuid4().hex}"
    bus = can.Bus(interface="virtual", channel=channel)
    peer = can.Bus(interface="virtual", channel=channel)
    proto = OdriveCanSimple(bus, VEHICLE, max_frames_per_poll=500)
    frames = random_frames(random.Random(7), 5_000)
    for msg in frames:
        peer.send(msg)
    for t in range(20):
        proto.poll(t)
    c = proto.counters
    assert c.rx_frames == len(frames) == c.rx_classified()
    bus.shutdown()
    peer.shutdown()


class _BrokenRecvBus(can.BusABC):
    def __init__(self) -> None:
        super().__init__(channel="broken")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        pass

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        raise can.CanOperationError("could not unpack received message")


def test_recv_failure_is_counted_not_raised() -> None:
    broken = _BrokenRecvBus()
    proto = OdriveCanSimple(broken, VEHICLE)
    proto.poll(0)
    proto.poll(1)
    broken.shutdown()
    assert proto.counters.rx_recv_errors == 2
    assert "could not unpack" in proto.last_rx_error
