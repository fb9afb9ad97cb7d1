"""CiA 402 protocol: byte-exact builders with no bus, the power state machine, the
start-up against canopen LocalNode drives in simulated time (ready, SDO abort,
stays disabled, silent), EMCY as a typed cause, and 100,000 random frames.

Constants are restated here from CiA 301 / CiA 402 and the vehicle file (a
second specification), not read from the implementation.
"""

from __future__ import annotations

import math
import struct
import uuid

import can
import numpy as np
import pytest

from firmware_bridge.can import make_drive_protocol
from firmware_bridge.can.cia402 import Cia402Drives
from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.configure import SdoRead, SdoWrite
from firmware_bridge.can.protocol import DriveSide
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultKind
from hil.sim.cia402 import Cia402SimPair

VEHICLE = load_vehicle("qolo_cia402")
NODE_L, NODE_R = 1, 2
GEAR = 12.64
RPM_PER_WHEEL_RADPS = GEAR * 60.0 / (2.0 * math.pi)   # motor rpm per wheel rad/s
TICK_NS = 2_000_000


def _bus_pair() -> tuple[can.BusABC, can.BusABC]:
    ch = f"cia-{uuid.uuid4().hex}"
    return can.Bus(interface="virtual", channel=ch), can.Bus(interface="virtual", channel=ch)


@pytest.fixture
def link():  # type: ignore[no-untyped-def]
    a, b = _bus_pair()
    proto = Cia402Drives(a, VEHICLE)
    sims = Cia402SimPair(b, VEHICLE, rng=np.random.default_rng(0), tick_rate_hz=500)
    yield proto, sims
    a.shutdown()
    b.shutdown()


def run_startup(proto: Cia402Drives, sims: Cia402SimPair, max_ticks: int = 1500) -> tuple:
    for i in range(max_ticks):
        t = i * TICK_NS
        sims.tick(t)
        st = proto.startup_step(t)
        proto.command(0.0, 0.0, t)
        if st.done:
            return st, t
    raise AssertionError("start-up neither ready nor failed")


# -- pure builders, byte-exact -------------------------------------------------------------
def test_command_bytes_and_signs() -> None:
    proto = Cia402Drives(can.Bus(interface="virtual", channel="nobus-1"), VEHICLE)
    left, right = proto.make_command(1.0, 2.0)
    assert (left.arbitration_id, right.arbitration_id) == (0x200 + NODE_L, 0x200 + NODE_R)
    ul, ur = round(1.0 * RPM_PER_WHEEL_RADPS), round(-2.0 * RPM_PER_WHEEL_RADPS)
    assert bytes(left.data) == struct.pack("<Hi", 0x0000, ul)   # disabled before start-up
    assert bytes(right.data) == struct.pack("<Hi", 0x0000, ur)  # right wheel sign -1
    assert ul == 121 and ur == -241
    assert not left.is_extended_id and left.dlc == 6


def test_stop_estop_clear_bytes() -> None:
    proto = Cia402Drives(can.Bus(interface="virtual", channel="nobus-2"), VEHICLE)
    for frames, cw in ((proto.make_stop(), 0x0002), (proto.make_estop(), 0x0000),
                       (proto.make_clear_errors(), 0x0080)):
        assert [m.arbitration_id for m in frames] == [0x201, 0x202]
        assert all(bytes(m.data) == bytes([cw, 0, 0, 0, 0, 0]) for m in frames)


def test_cia301_frame_builders() -> None:
    assert (f.nmt_frame(0x01, 5).arbitration_id, bytes(f.nmt_frame(0x01, 5).data)) == (
        0x000, b"\x01\x05")
    assert bytes(f.nmt_frame(0x80, 0).data) == b"\x80\x00"
    s = f.sync_frame()
    assert (s.arbitration_id, s.dlc) == (0x080, 0)
    m = f.sdo_download(1, 0x6060, 0, b"\x03")
    assert (m.arbitration_id, bytes(m.data)) == (0x601, bytes.fromhex("2f60600003000000"))
    assert bytes(f.sdo_download(2, 0x1017, 0, b"\x64\x00").data) == bytes.fromhex(
        "2b17100064000000")
    assert bytes(f.sdo_download(2, 0x1400, 1, (0x80000202).to_bytes(4, "little")).data) == (
        bytes.fromhex("2300140102020080"))


def test_startup_writes_in_order() -> None:
    proto = Cia402Drives(can.Bus(interface="virtual", channel="nobus-3"), VEHICLE)
    steps = proto._left.startup._steps
    last = steps[-1]   # before NMT start: 6061h read back, which must be 3 (profile velocity)
    assert isinstance(last, SdoRead) and (last.index, last.sub, last.expected) == (0x6061, 0, 3)
    assert last.kind is FaultKind.DRIVE_MODE_MISMATCH
    w = [x for x in steps if isinstance(x, SdoWrite)]
    assert len(w) == len(steps) - 1      # no identity in the vehicle file: no 1018h read
    head = [(x.index, x.sub, x.data) for x in w[:4]]
    assert head == [(0x1017, 0, b"\x64\x00"), (0x6060, 0, b"\x03"),
                    (0x1400, 1, (0x80000201).to_bytes(4, "little")), (0x1600, 0, b"\x00")]
    mapped = {(x.index, x.sub): x.data for x in w}
    assert mapped[(0x1600, 1)] == (0x60400010).to_bytes(4, "little")
    assert mapped[(0x1600, 2)] == (0x60FF0020).to_bytes(4, "little")
    assert mapped[(0x1A00, 1)] == (0x60410010).to_bytes(4, "little")
    assert mapped[(0x1A00, 2)] == (0x606C0020).to_bytes(4, "little")
    assert mapped[(0x1A01, 1)] == (0x60640020).to_bytes(4, "little")
    assert mapped[(0x1400, 5)] == (100).to_bytes(2, "little")   # command watchdog 0.1 s
    assert mapped[(0x1800, 5)] == (10).to_bytes(2, "little")    # feedback every 10 ms
    assert w[-1].index == 0x1801 and w[-1].data == (0x280 + NODE_L).to_bytes(4, "little")  # TPDO2 enabled


def test_command_in_place_equals_builder(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    run_startup(proto, sims)
    sent: list[can.Message] = []
    proto._log = lambda m: sent.append(m)
    proto.command(0.5, -0.7, 10**10)
    assert [bytes(m.data) for m in sent] == [bytes(m.data) for m in proto.make_command(0.5, -0.7)]
    assert bytes(sent[0].data)[:2] == b"\x0f\x00"   # enable operation once up


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1e12])
def test_command_refuses_unrepresentable(bad: float) -> None:
    proto = Cia402Drives(can.Bus(interface="virtual", channel="nobus-4"), VEHICLE)
    with pytest.raises(ValueError, match="not representable"):
        proto.make_command(bad, 0.0)
    with pytest.raises(ValueError):
        proto.command(0.0, bad, 0)
    assert proto.counters.tx_frames == 0


# -- the power state machine ------------------------------------------------------------------
@pytest.mark.parametrize("sw,state", [
    (0x0000, f.PowerState.NOT_READY_TO_SWITCH_ON), (0x0040, f.PowerState.SWITCH_ON_DISABLED),
    (0x0021, f.PowerState.READY_TO_SWITCH_ON), (0x0233, f.PowerState.SWITCHED_ON),
    (0x0637, f.PowerState.OPERATION_ENABLED), (0x0007, f.PowerState.QUICK_STOP_ACTIVE),
    (0x000F, f.PowerState.FAULT_REACTION_ACTIVE), (0x0008, f.PowerState.FAULT),
    (0x0018, f.PowerState.FAULT), (0x0060, f.PowerState.SWITCH_ON_DISABLED)])
def test_statusword_decoding(sw: int, state: f.PowerState) -> None:
    assert f.power_state(sw) is state


def test_controlword_steps() -> None:
    P = f.PowerState
    assert [f.next_controlword(s) for s in (P.SWITCH_ON_DISABLED, P.READY_TO_SWITCH_ON,
                                            P.SWITCHED_ON, P.OPERATION_ENABLED, P.FAULT)] == [
        0x06, 0x07, 0x0F, 0x0F, 0x80]
    assert f.next_controlword(P.QUICK_STOP_ACTIVE) == 0x00


# -- start-up against canopen LocalNode drives -----------------------------------------------
def test_startup_ready_then_driving(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    st, t = run_startup(proto, sims)
    assert st.ready, st.message
    for s in sims.drives:
        assert s.state is f.PowerState.OPERATION_ENABLED and s.node.nmt.state == "OPERATIONAL"
        assert s.node.sdo[0x6060].raw == 3 and s.node.sdo[0x1017].raw == 100
    for i in range(1, 400):
        sims.tick(t + i * TICK_NS)
        proto.poll(t + i * TICK_NS)
        proto.command(4.0, 4.0, t + i * TICK_NS)
    fl, fr = proto.feedback(DriveSide.LEFT), proto.feedback(DriveSide.RIGHT)
    assert fl.running and fr.running and not fl.faulted
    assert abs(fl.wheel_radps - 4.0) < 0.05 and abs(fr.wheel_radps - 4.0) < 0.05
    assert proto.position(DriveSide.LEFT) > 0
    c = proto.counters
    assert c.rx_frames == c.rx_classified() and c.rx_bad_length == c.rx_unknown == 0


def test_sdo_abort_is_a_named_startup_failure(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    sims.set_fault("sdo_abort", "right", index=0x6060, code=0x06090030)
    st, _ = run_startup(proto, sims)
    assert st.failed and st.cause is not None
    assert st.cause.kind is FaultKind.DRIVE_SDO_ABORT and st.cause.subject == "right"
    assert st.cause.value == 0x06090030   # typed: the abort code (the object in the text)
    assert "drive right (node 2): SDO abort writing 6060h:00 (mode of operation)" in st.message
    assert "0x06090030" in st.message and "drive left" not in st.message


def test_drive_that_stays_switch_on_disabled(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    sims.set_fault("stay_disabled", "left")
    st, t = run_startup(proto, sims)
    assert st.failed and t >= 2.0e9 - TICK_NS
    assert st.message == ("drive left (node 1): stays in Switch on disabled, "
                          "not Operation enabled within 2.0 s")


def test_silent_drive_no_heartbeat(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    sims.set_fault("silent", "right")
    st, _ = run_startup(proto, sims)
    assert st.failed and st.message == "drive right (node 2): no heartbeat within 2.0 s"


def test_restart_after_reset(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    st, t = run_startup(proto, sims)
    assert st.ready
    proto.stop(t)
    for i in range(1, 200):
        sims.tick(t + i * TICK_NS)
        proto.poll(t + i * TICK_NS)
    assert not proto.feedback(DriveSide.LEFT).running
    assert sims.left.state is f.PowerState.SWITCH_ON_DISABLED   # quick stop, then disabled
    t += 200 * TICK_NS
    for i in range(1500):
        sims.tick(t + i * TICK_NS)
        st = proto.startup_step(t + i * TICK_NS)
        if st.done:
            break
    assert st.ready


def test_emcy_is_a_typed_cause_and_faults_at_once(link) -> None:  # type: ignore[no-untyped-def]
    proto, sims = link
    _, t = run_startup(proto, sims)
    sims.set_fault("error", "left", emcy_code=0x2310)
    sims.tick(t + TICK_NS)
    proto.poll(t + TICK_NS)
    fb = proto.feedback(DriveSide.LEFT)
    assert fb.faulted and not fb.running and fb.error_code == 0x2310
    cause = proto.emergency(DriveSide.LEFT)
    assert cause is not None and cause.kind is FaultKind.DRIVE_EMERGENCY
    assert cause.subject == "left" and cause.value == 0x2310 and "Current" in cause.detail
    assert proto.counters.rx_emergency == 1


def test_send_failure_raises_can_link_error() -> None:
    class Dead(can.BusABC):
        def __init__(self) -> None:
            super().__init__(channel="dead")

        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            raise can.CanOperationError("transceiver dead")

        def _recv_internal(self, timeout: float | None):  # type: ignore[no-untyped-def]
            return None, False

    proto = make_drive_protocol(VEHICLE, Dead())
    assert isinstance(proto, Cia402Drives)  # the factory's table entry "cia402"
    proto.command(0.0, 0.0, 0)   # no PDO before NMT start: nothing sent, nothing failed
    assert proto.counters.tx_errors == 0
    with pytest.raises(CanLinkError, match=r"NMT to drive left \(node 1\)"):
        proto.startup_step(0)    # NMT pre-operational and the first SDO to each drive
    assert proto.counters.tx_errors == 4
    for dr in proto._drives.values():
        dr.startup.started = True   # as after NMT start
    with pytest.raises(CanLinkError, match="0x201") as info:
        proto.command(0.0, 0.0, TICK_NS)
    assert proto.counters.tx_errors == 6
    cause = info.value.cause  # typed: the first frame that failed, its drive
    assert cause is not None and cause.kind is FaultKind.CAN_SEND_FAILED
    assert cause.subject == "left" and cause.detail.startswith("RPDO1 to drive left (node 1)")


def test_cyclic_frame_ids_are_heartbeat_and_tpdo1() -> None:
    proto = Cia402Drives(can.Bus(interface="virtual", channel="nobus-ids"), VEHICLE)
    assert proto.cyclic_frame_ids(DriveSide.LEFT) == (0x700 + NODE_L, 0x180 + NODE_L)
    assert proto.cyclic_frame_ids(DriveSide.RIGHT) == (0x700 + NODE_R, 0x180 + NODE_R)


def test_rebase_time_moves_every_time_the_protocol_keeps(link) -> None:  # type: ignore[no-untyped-def]
    """As the bench does: drives brought up at negative run time, then run time 0 is
    now; the start-up's own times move too, so feedback stays fresh and the drive up."""
    proto, sims = link
    st, t = run_startup(proto, sims)
    assert st.ready
    fb = proto.feedback(DriveSide.LEFT)
    hb, tp = fb.heartbeat_t_ns, fb.feedback_t_ns
    assert hb is not None and tp is not None
    proto.rebase_time(t)
    assert (fb.heartbeat_t_ns, fb.feedback_t_ns) == (hb - t, tp - t)
    assert proto.startup_step(0).ready  # kept until reset
    proto.reset_startup()  # a new start-up from the rebased origin comes up again
    for i in range(1, 1500):
        now = i * TICK_NS
        sims.tick(t + now)
        st = proto.startup_step(now)
        proto.command(0.0, 0.0, now)
        if st.done:
            break
    assert st.ready, st.message


def test_own_frames_echoed_are_counted_not_used() -> None:
    a, b = _bus_pair()
    proto = Cia402Drives(a, VEHICLE)
    frames = [*proto.make_command(1.0, 1.0), f.nmt_frame(1, 1), f.sync_frame(),
              f.sdo_download(1, 0x6060, 0, b"\x03")]
    proto.send_batch(frames, 0)
    for m in frames:  # handed back unmarked, as udp_multicast does: echoes by their data
        b.send(m)
    proto.poll(0)
    assert proto.counters.rx_echo == 5 and proto.feedback(DriveSide.LEFT).feedback_t_ns is None
    assert proto.counters.rx_foreign == 0 and proto.foreign_last is None
    a.shutdown()
    b.shutdown()


# -- 100,000 random frames --------------------------------------------------------------------
def test_random_frames_never_raise_and_are_all_counted() -> None:
    proto = Cia402Drives(can.Bus(interface="virtual", channel="nobus-5"), VEHICLE)
    rng = np.random.default_rng(402)
    ours = np.array([base + n for base in (0x080, 0x180, 0x280, 0x580, 0x700, 0x200, 0x600)
                     for n in (NODE_L, NODE_R)] + [0x000, 0x080])
    n = 100_000
    ids = np.where(rng.random(n) < 0.7, rng.choice(ours, n), rng.integers(0, 0x800, n))
    lengths = rng.integers(0, 9, n)
    payload = rng.integers(0, 256, (n, 8), dtype=np.uint8)
    flags = rng.random((n, 3))
    for i in range(n):
        msg = can.Message(arbitration_id=int(ids[i]), data=payload[i, :lengths[i]].tobytes(),
                          is_extended_id=bool(flags[i, 0] < 0.02),
                          is_remote_frame=bool(flags[i, 1] < 0.02),
                          is_error_frame=bool(flags[i, 2] < 0.01))
        proto.handle_frame(msg, i * 1000)
    c = proto.counters
    assert c.rx_frames == n == c.rx_classified()
    assert min(c.rx_feedback, c.rx_heartbeat, c.rx_emergency, c.rx_bad_length,
               c.rx_unknown, c.rx_foreign, c.rx_sdo, c.rx_error_frames, c.rx_remote) > 0
    for side in DriveSide:
        fb = proto.feedback(side)
        assert math.isfinite(fb.wheel_radps)


def test_cyclic_sync_velocity_with_sync() -> None:
    """Mode 9: the host sends SYNC every sync_period_s; the drives apply RPDO1 and send
    their TPDOs (every 5th SYNC here) on it."""
    csv = VEHICLE.model_copy(update={"drive": VEHICLE.drive.model_copy(update={
        "mode_of_operation": "cyclic_sync_velocity", "sync_period_s": 0.002})})
    a, b = _bus_pair()
    proto = Cia402Drives(a, csv)
    sims = Cia402SimPair(b, csv, rng=np.random.default_rng(0), tick_rate_hz=500)
    st, t = run_startup(proto, sims)
    assert st.ready, st.message
    assert sims.left.node.sdo[0x6060].raw == 9 and sims.left.node.sdo[0x1800][2].raw == 5
    syncs = []
    proto._log = lambda m: syncs.append(m.arbitration_id == 0x080)
    for i in range(1, 300):
        sims.tick(t + i * TICK_NS)
        proto.poll(t + i * TICK_NS)
        proto.command(3.0, 3.0, t + i * TICK_NS)
    fb = proto.feedback(DriveSide.LEFT)
    assert fb.running and abs(fb.wheel_radps - 3.0) < 0.05
    assert sum(syncs) == 299   # one SYNC per 2 ms tick
    a.shutdown()
    b.shutdown()


def test_a_drive_leaving_operational_is_not_running(link) -> None:  # type: ignore[no-untyped-def]
    """NMT pre-operational (a reset, another master): the drive ignores RPDOs from then
    on; its next heartbeat says so and the drive is not running at once."""
    proto, sims = link
    _, t = run_startup(proto, sims)
    assert proto.feedback(DriveSide.RIGHT).running
    sims.right.handle(f.nmt_frame(f.NMT_PRE_OPERATIONAL, NODE_R), t)
    for i in range(1, 60):   # up to one heartbeat period (0.1 s)
        sims.tick(t + i * TICK_NS)
        proto.poll(t + i * TICK_NS)
        proto.command(1.0, 1.0, t + i * TICK_NS)
        if not proto.feedback(DriveSide.RIGHT).running:
            break
    fb = proto.feedback(DriveSide.RIGHT)
    assert not fb.running and not fb.faulted and i * TICK_NS <= 100_000_000
    assert proto.feedback(DriveSide.LEFT).running
