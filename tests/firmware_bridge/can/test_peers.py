"""One controller per bus: what the program listens for at start-up
(:func:`firmware_bridge.can.peers.listen_for_peers`), and the running controller's
watch on the status frame id (another controller's status is its own cause)."""

from __future__ import annotations

import time
import uuid

import can
import pytest

from firmware_bridge.can.odrive import OdriveCanSimple
from firmware_bridge.can.peers import listen_for_peers
from firmware_bridge.can.status import STATUS_FRAME_ID
from firmware_bridge.config import load_vehicle
from firmware_bridge.faults import FaultKind

VEHICLE = load_vehicle("qolo")
LISTEN_NS = 30_000_000


def pair() -> tuple[can.BusABC, can.BusABC]:
    ch = f"peers-{uuid.uuid4().hex}"
    return (can.Bus(interface="virtual", channel=ch, receive_own_messages=True),
            can.Bus(interface="virtual", channel=ch))


@pytest.mark.parametrize(("aid", "kind"), [
    (STATUS_FRAME_ID, FaultKind.CAN_SECOND_CONTROLLER),   # another controller's status
    (0x00D, FaultKind.CAN_FOREIGN_COMMAND),               # another master driving node 0
])
def test_another_controllers_frame_at_start_up_is_found(aid: int, kind: FaultKind) -> None:
    ours, other = pair()
    try:
        proto = OdriveCanSimple(ours, VEHICLE)
        proto.watch_id(STATUS_FRAME_ID, FaultKind.CAN_SECOND_CONTROLLER)
        other.send(can.Message(arbitration_id=0x001, is_extended_id=False, data=bytes(8)))
        other.send(can.Message(arbitration_id=aid, is_extended_id=False, data=b"\x03\x00"))
        peer = listen_for_peers(ours, proto.own_ids(), LISTEN_NS, time.monotonic_ns)
        assert peer is not None and (peer.arbitration_id, peer.kind) == (aid, kind)
        assert peer.cause().kind is kind and f"id 0x{aid:03X}" in peer.cause().detail
    finally:
        ours.shutdown()
        other.shutdown()


def test_a_quiet_bus_or_only_drive_traffic_or_our_own_echo_is_no_peer() -> None:
    ours, other = pair()
    try:
        proto = OdriveCanSimple(ours, VEHICLE)
        proto.watch_id(STATUS_FRAME_ID, FaultKind.CAN_SECOND_CONTROLLER)
        other.send(can.Message(arbitration_id=0x001, is_extended_id=False, data=bytes(8)))
        ours.send(can.Message(arbitration_id=STATUS_FRAME_ID, is_extended_id=False,
                              data=bytes(8)))  # looped back to us, marked ours
        t0 = time.monotonic_ns()
        assert listen_for_peers(ours, proto.own_ids(), LISTEN_NS, time.monotonic_ns) is None
        assert time.monotonic_ns() - t0 >= LISTEN_NS
    finally:
        ours.shutdown()
        other.shutdown()


def test_a_running_controller_sees_another_status_frame_but_not_its_own_echo() -> None:
    ours, other = pair()
    try:
        proto = OdriveCanSimple(ours, VEHICLE)
        proto.watch_id(STATUS_FRAME_ID, FaultKind.CAN_SECOND_CONTROLLER)
        mine = can.Message(arbitration_id=STATUS_FRAME_ID, is_extended_id=False,
                           data=bytes([2, 0, 0, 0, 0, 0, 0, 0]), is_rx=True)
        proto.note_sent(mine)
        proto.handle_frame(mine, 1)  # udp_multicast's unmarked echo: ours
        assert proto.counters.rx_echo == 1 and proto.foreign_last is None
        proto.handle_frame(can.Message(arbitration_id=STATUS_FRAME_ID, is_extended_id=False,
                                       data=bytes([3, 0, 0, 0, 0, 0, 0, 0])), 2)
        f = proto.foreign_last
        assert f is not None and f.kind is FaultKind.CAN_SECOND_CONTROLLER and f.t_ns == 2
    finally:
        ours.shutdown()
        other.shutdown()


def test_the_listening_time_is_a_validated_vehicle_key() -> None:
    assert VEHICLE.status.peer_listen_ns == 60_000_000  # three status periods
    with pytest.raises(ValueError, match="peer_listen_ns"):
        VEHICLE.status.model_validate({**VEHICLE.status.model_dump(), "peer_listen_ns": -1})
