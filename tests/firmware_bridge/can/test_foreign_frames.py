"""Foreign commands: a frame on one of our host-to-drive ids that we did not send.

Both drive protocols (ODrive CAN Simple, CiA 402) share the rule in their base
(``DriveProtocol.handle_frame``): such a frame of any length is counted in
``rx_foreign`` and kept (id, data, time) for the controller, which latches
``CAN_FOREIGN_COMMAND``; the echo of a frame we sent (``virtual`` marks it ``is_rx``
False; ``udp_multicast`` hands it back unmarked, recognised by its data) never is.
The host-to-drive ids are restated here from the protocols' specifications.
"""

from __future__ import annotations

import uuid

import can
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.can.cia402 import Cia402Drives
from firmware_bridge.can.odrive import OdriveCanSimple
from firmware_bridge.can.protocol import ECHO_MEMORY_FRAMES, DriveProtocol
from firmware_bridge.config import load_vehicle
from firmware_bridge.faults import FaultKind
from tests.support.hypothesis_profiles import costly

ODRIVE = load_vehicle("qolo")       # nodes 0, 1
CIA402 = load_vehicle("qolo_cia402")  # nodes 1, 2
#: ODrive: node << 5 | Set_Axis_State 0x07, Set_Controller_Mode 0x0B, Set_Input_Vel 0x0D,
#: Clear_Errors 0x18, Estop 0x02
ODRIVE_HOST_IDS = sorted(n << 5 | c for n in (0, 1) for c in (0x02, 0x07, 0x0B, 0x0D, 0x18))
#: CiA 402: NMT 0x000, SYNC 0x080, RPDO1 0x200 + node, SDO request 0x600 + node
CIA402_HOST_IDS = sorted([0x000, 0x080, *(b + n for n in (1, 2) for b in (0x200, 0x600))])
PROTOCOLS = {"odrive": (OdriveCanSimple, ODRIVE, ODRIVE_HOST_IDS),
             "cia402": (Cia402Drives, CIA402, CIA402_HOST_IDS)}


def make(name: str) -> tuple[DriveProtocol, can.BusABC]:
    cls, vehicle, _ = PROTOCOLS[name]
    bus = can.Bus(interface="virtual", channel=f"foreign-{uuid.uuid4().hex}")
    return cls(bus, vehicle), bus


def rx(aid: int, data: bytes) -> can.Message:
    """A frame as another node's (or udp_multicast's echo) arrives: is_rx True."""
    return can.Message(arbitration_id=aid, is_extended_id=False, data=data, is_rx=True)


def test_restated_host_ids_are_the_protocols_own() -> None:
    for name, (_, _, ids) in PROTOCOLS.items():
        proto, bus = make(name)
        assert sorted(proto._tx_ids) == ids, name
        bus.shutdown()


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
@given(data=st.data())
@costly()
def test_any_frame_on_our_command_ids_not_sent_by_us_is_foreign(name: str,
                                                                 data: st.DataObject) -> None:
    proto, bus = make(name)
    try:
        ids = PROTOCOLS[name][2]
        frames = data.draw(st.lists(st.tuples(st.sampled_from(ids), st.binary(max_size=8)),
                                    min_size=1, max_size=20))
        for t, (aid, payload) in enumerate(frames):
            proto.handle_frame(rx(aid, payload), t)  # never raises
        c = proto.counters
        assert c.rx_foreign == len(frames) and c.rx_echo == 0
        assert c.rx_frames == c.rx_classified()
        last = proto.foreign_last
        assert last is not None and (last.arbitration_id, last.data, last.t_ns) == (
            frames[-1][0], frames[-1][1], len(frames) - 1)
        cause = last.cause()
        assert cause.kind is FaultKind.CAN_FOREIGN_COMMAND and cause.value == frames[-1][0]
        assert f"id 0x{frames[-1][0]:03X}" in cause.detail
    finally:
        bus.shutdown()


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
@given(steps=st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=1,
                      max_size=ECHO_MEMORY_FRAMES // 2))
@costly()
def test_echoes_of_our_own_frames_are_never_foreign(name: str,
                                                    steps: list[tuple[float, float]]) -> None:
    # udp_multicast hands a sender its own frames back, unmarked: each is an echo, once
    proto, bus = make(name)
    try:
        sent: list[tuple[int, bytes]] = []
        for t, (vl, vr) in enumerate(steps):
            frames = proto.make_command(vl, vr)
            proto.send_batch(frames, t)
            sent += [(m.arbitration_id, bytes(m.data)) for m in frames]
        for aid, payload in sent:
            proto.handle_frame(rx(aid, payload), len(steps))
        c = proto.counters
        assert (c.rx_echo, c.rx_foreign) == (len(sent), 0) and proto.foreign_last is None
        aid, payload = sent[-1]  # the same frame once more: nobody sent it this time
        proto.handle_frame(rx(aid, payload), len(steps) + 1)
        assert c.rx_foreign == 1 and c.rx_frames == c.rx_classified()
    finally:
        bus.shutdown()


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
def test_own_frames_looped_back_by_the_backend_are_echoes(name: str) -> None:
    cls, vehicle, _ = PROTOCOLS[name]
    bus = can.Bus(interface="virtual", channel=f"own-{uuid.uuid4().hex}",
                  receive_own_messages=True)
    proto = cls(bus, vehicle)
    for t in range(50):
        proto.command(1.0, -1.0, t)
        proto.send_batch(proto.make_stop(), t)
        proto.poll(t)
    c = proto.counters
    assert c.rx_echo == c.tx_frames > 0 and c.rx_foreign == 0
    bus.shutdown()


def test_a_frame_on_another_nodes_ids_is_not_foreign() -> None:
    # only our drives' command ids: node 5's Set_Input_Vel is someone else's business
    proto, bus = make("odrive")
    proto.handle_frame(rx(5 << 5 | 0x0D, bytes(8)), 0)
    assert proto.counters.rx_foreign == 0 and proto.counters.rx_unknown == 1
    bus.shutdown()
