"""One contract for every simulated drive pair (hil.sim.base.SimPairABC), run on each
protocol's simulator by a subclass that sets only class attributes.

The host side is the controller's own protocol (``make_drive_protocol`` on a second
``virtual`` bus): it brings the drives up, commands them and reads their feedback,
so every test is protocol-neutral. The drives' frames are told apart by the ids the
protocol names (``cyclic_frame_ids``: heartbeat, speed feedback). Each subclass
restates its protocol's fault kinds, periods and error code (a second specification,
not read from the simulator); every fault kind a protocol takes has a test.
"""

from __future__ import annotations

import itertools
from typing import Any, ClassVar

import can
import numpy as np
import pytest

from firmware_bridge.can import make_drive_protocol
from firmware_bridge.can.protocol import DriveProtocol, DriveSide
from firmware_bridge.config import VehicleConfig, load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultKind as Cause
from hil.sim.base import SimPairABC
from hil.sim.cia402 import Cia402SimPair
from hil.sim.faults import FaultKind, TimedFault
from hil.sim.odrive import DriveSimPair
from hil.sim.registry import SIM_PAIRS, make_sim_pair, sim_pair_class

TICK_NS = 2_000_000
_channels = itertools.count()


class Rig:
    """A pair on one ``virtual`` bus and the host's protocol on another of the channel."""

    def __init__(self, vehicle: VehicleConfig, seed: int = 0,
                 node_ids: tuple[int, int] | None = None) -> None:
        ch = f"sim-contract-{next(_channels)}"
        self.sim_bus = can.Bus(interface="virtual", channel=ch, preserve_timestamps=True)
        self.host_bus = can.Bus(interface="virtual", channel=ch)
        self.pair = make_sim_pair(self.sim_bus, vehicle, rng=np.random.default_rng(seed),
                                  tick_rate_hz=500, node_ids=node_ids)
        self.frames: list[can.Message] = []
        self.proto: DriveProtocol = make_drive_protocol(vehicle, self.host_bus,
                                                        log=self.frames.append)
        self.t_ns = 0
        self.status: Any = None

    def close(self) -> None:
        self.sim_bus.shutdown()
        self.host_bus.shutdown()

    def run(self, seconds: float, vel: float | None = None) -> list[can.Message]:
        """Tick as the controller would (start-up until done, then ``vel`` wheel rad/s to
        both drives, or nothing when None); the frames logged meanwhile."""
        n0 = len(self.frames)
        for _ in range(round(seconds * 1e9 / TICK_NS)):
            t = self.t_ns
            self.pair.tick(t)
            self.proto.poll(t)
            if self.status is None or not self.status.done:
                self.status = self.proto.startup_step(t)
                self.proto.command(0.0, 0.0, t)
            elif vel is not None:
                self.proto.command(vel, vel, t)
            self.t_ns += TICK_NS
        return self.frames[n0:]

    def start(self) -> None:
        self.run(3.0, 0.0)
        assert self.status is not None and self.status.ready, self.status

    def of(self, frames: list[can.Message], side: DriveSide, which: int) -> list[can.Message]:
        """The frames of one drive's heartbeat (``which`` 0) or speed feedback (1)."""
        aid = self.proto.cyclic_frame_ids(side)[which]
        return [m for m in frames if m.arbitration_id == aid and not m.is_remote_frame]


class SimPairContract:
    """The contract; a subclass sets the class attributes below."""

    VEHICLE: ClassVar[str]
    PAIR: ClassVar[type[SimPairABC]]
    #: the fault kinds the protocol takes (restated)
    FAULT_KINDS: ClassVar[tuple[str, ...]]
    HEARTBEAT_PERIOD_S: ClassVar[float]
    FEEDBACK_PERIOD_S: ClassVar[float]
    #: parameters of the ``error`` fault and the error code the protocol then reports
    ERROR_PARAMS: ClassVar[dict[str, int]]
    ERROR_CODE: ClassVar[int]
    #: a parameter the ``error`` fault refuses
    BAD_ERROR_PARAMS: ClassVar[dict[str, int]]
    #: node ids of another pair on the same bus (not the vehicle file's)
    OTHER_NODES: ClassVar[tuple[int, int]]
    #: speed feedback frames beyond the periodic ones when the drive starts following a
    #: command (CiA 402: event-driven TPDOs on each change of the statusword)
    FEEDBACK_EVENTS: ClassVar[int] = 0

    @pytest.fixture
    def rig(self) -> Any:
        r = Rig(load_vehicle(self.VEHICLE))
        yield r
        r.close()

    def _needs(self, kind: str) -> None:
        if kind not in self.FAULT_KINDS:
            pytest.skip(f"{kind} is not a fault of {self.PAIR.PROTOCOL}")

    # -- the seam --------------------------------------------------------------------
    def test_registry_builds_this_pair(self) -> None:
        v = load_vehicle(self.VEHICLE)
        assert sim_pair_class(v.drive.protocol) is self.PAIR
        assert self.PAIR.PROTOCOL == v.drive.protocol and v.drive.protocol in SIM_PAIRS.names()
        r = Rig(v)
        try:
            assert type(r.pair) is self.PAIR and isinstance(r.pair, SimPairABC)
            assert r.pair.drive(DriveSide.LEFT) is r.pair.left is r.pair.drive("left")
            assert r.pair.drives == (r.pair.left, r.pair.right)
            assert (r.pair.left.node_id, r.pair.right.node_id) == (
                v.drive.node_ids.left, v.drive.node_ids.right)
        finally:
            r.close()

    def test_kinds_are_the_restated_ones_each_with_a_test(self) -> None:
        assert self.PAIR.fault_kinds() == tuple(FaultKind(k) for k in self.FAULT_KINDS)
        tested = {n.removeprefix("test_fault_") for n in dir(SimPairContract)
                  if n.startswith("test_fault_")}
        assert set(self.FAULT_KINDS) <= tested   # every kind of the protocol has a test

    def test_other_kinds_sides_and_parameters_refused(self, rig: Rig) -> None:
        for kind in FaultKind:
            if kind not in self.FAULT_KINDS:
                with pytest.raises(ConfigError, match=kind.value):
                    rig.pair.set_fault(kind, "left")
        with pytest.raises(ConfigError, match="side"):
            rig.pair.set_fault("silent", "middle")
        with pytest.raises(ConfigError, match="side"):
            rig.pair.drive("middle")
        with pytest.raises(ConfigError, match=r"drop\.p"):
            rig.pair.set_fault("drop", "both", p=1.5)
        with pytest.raises(ConfigError, match="error"):
            rig.pair.set_fault("error", "both", **self.BAD_ERROR_PARAMS)
        assert rig.pair.left.faults == {} and rig.pair.right.faults == {}  # nothing injected

    def test_equal_node_ids_refused(self) -> None:
        v = load_vehicle(self.VEHICLE)
        with can.Bus(interface="virtual", channel=f"sim-contract-{next(_channels)}") as bus, \
                pytest.raises(ConfigError, match="node_ids"):
            self.PAIR(bus, v, rng=np.random.default_rng(0), tick_rate_hz=500,
                      node_ids=(self.OTHER_NODES[0], self.OTHER_NODES[0]))

    def test_registers_one_scheduler_task(self, rig: Rig) -> None:
        got: list[tuple[str, int, object, int]] = []

        class Sched:
            def add_task(self, name: str, rate_hz: int, fn: object, *, order: int = 0) -> None:
                got.append((name, rate_hz, fn, order))
        rig.pair.add_to(Sched())
        assert got == [("drive_sim", 500, rig.pair.tick, 10)]

    # -- behaviour through the host's protocol ------------------------------------------
    def test_comes_up_and_follows_the_command(self, rig: Rig) -> None:
        assert not any(d.running for d in rig.pair.drives)
        rig.start()
        assert all(d.running for d in rig.pair.drives)
        rig.run(1.0, 3.0)
        for side in DriveSide:
            fb = rig.proto.feedback(side)
            assert fb.running and not fb.faulted
            assert fb.wheel_radps == pytest.approx(3.0, abs=0.05)
        g = load_vehicle(self.VEHICLE).geometry
        assert abs(rig.pair.left.vel_turns_s) == pytest.approx(
            3.0 * g.gear_ratio / (2 * np.pi), rel=0.02)

    def test_cyclic_frames_at_their_periods(self, rig: Rig) -> None:
        rig.start()
        frames = rig.run(2.0, 1.0)
        for side in DriveSide:
            assert len(rig.of(frames, side, 0)) == pytest.approx(2.0 / self.HEARTBEAT_PERIOD_S,
                                                                  abs=1)
            n = len(rig.of(frames, side, 1))
            assert 2.0 / self.FEEDBACK_PERIOD_S - 1 <= n <= (
                2.0 / self.FEEDBACK_PERIOD_S + 1 + self.FEEDBACK_EVENTS)

    def test_frames_of_other_nodes_change_nothing(self) -> None:
        v = load_vehicle(self.VEHICLE)
        r = Rig(v, node_ids=self.OTHER_NODES)   # the host speaks to the file's node ids
        try:
            r.run(1.0, 1.0)
            assert not any(d.running for d in r.pair.drives)
        finally:
            r.close()

    def test_deterministic_for_a_seed(self) -> None:
        def frames(seed: int) -> list[tuple[int, bytes, float]]:
            r = Rig(load_vehicle(self.VEHICLE), seed=seed)
            try:
                r.start()
                r.pair.set_fault("drop", "both", p=0.2)
                r.pair.set_fault("corrupt", "left", p=0.3)
                r.run(0.5, 2.0)
                return [(m.arbitration_id, bytes(m.data), m.timestamp) for m in r.frames]
            finally:
                r.close()
        assert frames(3) == frames(3)
        assert frames(3) != frames(4)

    def test_timeline_applies_in_time_order(self, rig: Rig) -> None:
        faults = [TimedFault(0.5, None, "drive_silent", "silent", "right"),
                  TimedFault(0.2, 0.4, "frame_loss", "drop", "both", {"p": 0.5})]
        steps = rig.pair.timeline(faults)
        assert [(s.t_s, s.text) for s in steps] == [
            (0.2, "frame_loss injected (both)"), (0.4, "frame_loss cleared (both)"),
            (0.5, "drive_silent injected (right)")]
        steps[0].apply()
        assert FaultKind.DROP in rig.pair.left.faults and FaultKind.DROP in rig.pair.right.faults
        steps[1].apply()
        steps[2].apply()
        assert rig.pair.left.faults == {} and list(rig.pair.right.faults) == [FaultKind.SILENT]
        with pytest.raises(ConfigError):   # checked when the timeline is made
            rig.pair.timeline([TimedFault(0.1, None, "x", "drop", "left", {"p": 2.0})])

    def test_status_line_names_both_drives(self, rig: Rig) -> None:
        rig.start()
        rig.pair.set_fault("drop", "left", p=0.1)
        line = rig.pair.status_line(1_500_000_000)
        assert line.startswith("drive-sim t=    1.5s")
        for name, d in (("L", rig.pair.left), ("R", rig.pair.right)):
            assert f"{name}[{d.node_id}] {d.status_text()} vel=" in line
        assert "faults=drop" in line and "faults=-" in line

    # -- every fault kind ---------------------------------------------------------------
    def test_fault_silent(self, rig: Rig) -> None:
        self._needs("silent")
        rig.start()
        rig.pair.set_fault("silent", "right")
        frames = rig.run(0.5, 1.0)
        assert rig.of(frames, DriveSide.RIGHT, 0) == rig.of(frames, DriveSide.RIGHT, 1) == []
        assert rig.of(frames, DriveSide.LEFT, 0) and rig.of(frames, DriveSide.LEFT, 1)
        assert rig.pair.right.counters.rx_dropped > 0 and rig.pair.left.counters.rx_dropped == 0
        rig.pair.clear_fault("silent", "right")
        assert rig.of(rig.run(0.5), DriveSide.RIGHT, 0)

    def test_fault_drop(self, rig: Rig) -> None:
        self._needs("drop")
        rig.start()
        rig.pair.set_fault("drop", "left", p=0.5)
        frames = rig.run(2.0, 1.0)
        c = rig.pair.left.counters
        sent = len(rig.of(frames, DriveSide.LEFT, 1))
        assert 0.3 < sent / (2.0 / self.FEEDBACK_PERIOD_S) < 0.7
        assert c.tx_dropped > 0 and c.rx_dropped > 0
        assert rig.pair.right.counters.tx_dropped == 0

    def test_fault_corrupt(self, rig: Rig) -> None:
        self._needs("corrupt")
        rig.start()
        c = rig.pair.left.counters
        sent0, good = c.tx_frames, {len(m.data) for m in rig.of(rig.frames, DriveSide.LEFT, 1)}
        rig.pair.set_fault("corrupt", "left", p=1.0, mode="length")
        fb = rig.of(rig.run(0.5, 1.0), DriveSide.LEFT, 1)
        assert len(good) == 1 and fb and all(len(m.data) not in good for m in fb)
        assert c.tx_corrupted == c.tx_frames - sent0 > 0   # every frame sent since
        assert rig.pair.right.counters.tx_corrupted == 0

    def test_fault_no_feedback(self, rig: Rig) -> None:
        self._needs("no_feedback")
        rig.start()
        rig.pair.set_fault("no_feedback", "left")
        frames = rig.run(0.5, 1.0)
        assert rig.of(frames, DriveSide.LEFT, 1) == [] and rig.of(frames, DriveSide.LEFT, 0)
        assert rig.of(frames, DriveSide.RIGHT, 1)
        rig.pair.clear_fault("no_feedback", "left")
        assert rig.of(rig.run(0.2, 1.0), DriveSide.LEFT, 1)

    def test_fault_error(self, rig: Rig) -> None:
        self._needs("error")
        rig.start()
        rig.pair.set_fault("error", "left", **self.ERROR_PARAMS)
        rig.run(0.3, 1.0)
        fb = rig.proto.feedback(DriveSide.LEFT)
        assert fb.faulted and not fb.running and fb.error_code & self.ERROR_CODE
        assert not rig.pair.left.running and rig.pair.right.running
        rig.pair.clear_fault("error", "left")
        rig.run(0.1, 1.0)
        assert not rig.pair.left.running   # latched until the drive is told to clear it

    def test_fault_heartbeat_stop(self, rig: Rig) -> None:
        self._needs("heartbeat_stop")
        rig.start()
        rig.pair.set_fault("heartbeat_stop", "right")
        frames = rig.run(0.5, 1.0)
        assert rig.of(frames, DriveSide.RIGHT, 0) == [] and rig.of(frames, DriveSide.RIGHT, 1)
        rig.pair.clear_fault("heartbeat_stop", "right")
        assert rig.of(rig.run(0.5, 1.0), DriveSide.RIGHT, 0)

    def test_fault_stay_disabled(self, rig: Rig) -> None:
        self._needs("stay_disabled")
        rig.pair.set_fault("stay_disabled", "left")
        rig.run(3.0, 0.0)
        assert rig.status.failed and "drive left" in rig.status.message
        assert not rig.pair.left.running

    def test_fault_sdo_abort(self, rig: Rig) -> None:
        self._needs("sdo_abort")
        rig.pair.set_fault("sdo_abort", "right", index=0x6060, code=0x06090030)
        rig.run(3.0, 0.0)
        st = rig.status
        assert st.failed and st.cause is not None
        assert st.cause.kind is Cause.DRIVE_SDO_ABORT and st.cause.subject == "right"
        assert st.cause.value == 0x06090030

    def test_fault_wrong_mode(self, rig: Rig) -> None:
        self._needs("wrong_mode")
        rig.pair.set_fault("wrong_mode", "left", mode=1)
        rig.run(3.0, 0.0)
        st = rig.status
        assert st.failed and st.cause is not None and st.cause.subject == "left"
        assert st.cause.kind is Cause.DRIVE_MODE_MISMATCH
        assert (st.cause.value, st.cause.bound) == (1, 3)   # 6061h, the mode set (pv)
        assert not rig.pair.left.running and "drive right" not in st.message

    def test_fault_rpdo_loss(self, rig: Rig) -> None:
        self._needs("rpdo_loss")
        rig.start()
        rig.pair.set_fault("rpdo_loss", "right")
        rig.run(0.3, 1.0)      # past the RPDO deadline, the command watchdog (0.1 s)
        cause = rig.proto.emergency(DriveSide.RIGHT)  # type: ignore[attr-defined]
        assert cause is not None and cause.kind is Cause.DRIVE_EMERGENCY
        assert cause.value == 0x8250 and rig.proto.feedback(DriveSide.RIGHT).faulted
        assert rig.pair.left.running

    def test_fault_nmt_reset(self, rig: Rig) -> None:
        self._needs("nmt_reset")
        rig.start()
        n0 = len(rig.frames)
        rig.pair.set_fault("nmt_reset", "left", command="reset_node")
        frames = rig.run(0.05, 1.0)
        boot = [m for m in rig.frames[n0:] if m.arbitration_id == 0x700 + rig.pair.left.node_id]
        assert boot and bytes(boot[0].data) == b"\x00"   # boot-up, then no heartbeat (1017h 0)
        assert not rig.pair.left.running and rig.pair.right.running
        assert not rig.proto.feedback(DriveSide.LEFT).running
        assert rig.of(frames, DriveSide.LEFT, 1) == []   # Pre-operational: no TPDO


class TestOdrivePair(SimPairContract):
    VEHICLE = "qolo"
    PAIR = DriveSimPair
    FAULT_KINDS = ("silent", "error", "drop", "corrupt", "no_feedback")
    HEARTBEAT_PERIOD_S = 0.1
    FEEDBACK_PERIOD_S = 0.01
    ERROR_PARAMS: ClassVar[dict[str, int]] = {"axis_error": 0x100}
    ERROR_CODE = 0x100
    BAD_ERROR_PARAMS: ClassVar[dict[str, int]] = {"axis_error": 0}
    OTHER_NODES = (5, 6)


class TestCia402Pair(SimPairContract):
    VEHICLE = "qolo_cia402"
    PAIR = Cia402SimPair
    FAULT_KINDS = ("silent", "error", "drop", "corrupt", "no_feedback", "heartbeat_stop",
                   "stay_disabled", "sdo_abort", "wrong_mode", "rpdo_loss", "nmt_reset")
    HEARTBEAT_PERIOD_S = 0.1
    FEEDBACK_PERIOD_S = 0.01
    ERROR_PARAMS: ClassVar[dict[str, int]] = {"emcy_code": 0x2310}
    ERROR_CODE = 0x2310
    BAD_ERROR_PARAMS: ClassVar[dict[str, int]] = {"emcy_code": 0x10000}
    OTHER_NODES = (5, 6)
    FEEDBACK_EVENTS = 4     # statusword bits 10 (target reached) and 12 (speed = 0)
