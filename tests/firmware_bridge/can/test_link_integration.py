"""The controller commanding two drives over a real python-can bus (issue 4, "must show").

1. **Contract** (written once, python-can ``back2back`` style: subclasses change
   only class attributes): startup (both drives report CLOSED_LOOP_CONTROL, the
   controller reaches WAIT_NEUTRAL, then READY after the neutral hold), driving
   (DRIVING, a forward command), the measured wheel speeds follow the commanded
   ones (within 5 % + 0.3 rad/s once the ramp is over), and shutdown (zero
   velocity + IDLE: both drives report IDLE in their heartbeats). Judged only from
   the controller's side of the link, so it runs on every backend:

   * ``virtual`` with two in-process simulated drives, simulated time;
   * ``udp_multicast`` with ``hil drive-sim`` as a separate process (fresh
     multicast group per run; our own frames are echoed and filtered by the
     protocol), wall-clock time;
   * ``socketcan`` (``vcan0``) the same at the emulation vehicle's timing, skipped when
     the kernel has no AF_CAN (run for real by ``scripts/vm-socketcan``).

2. **Faults** on ``virtual`` in simulated time, each while driving at ~1 m/s,
   injected at t0 = 2.0 s; bound on latching the fault (T = 2 ms):

   ====================  =====================================
   drive silent          feedback_timeout_s (0.05 s) + 2T
   no feedback           feedback_timeout_s + 2T
   drive error           heartbeat_period_s (0.1 s) + 2T
   heartbeat missing     heartbeat_timeout_s (0.25 s) + 2T (vehicle with a 0.5 s
                         feedback timeout, so the heartbeat is what is missed)
   CAN send failure      T (the next command fails)
   error-passive/bus-off T (the next poll reads the SocketCAN error frame)
   ====================  =====================================

   then the safe stop: the command reaches zero within ``|v|/a_emergency + T``
   of the trip, and both drives are IDLE within ``command_watchdog_s + 2T`` of
   that (the healthy one through our zero velocity + IDLE frames, a silent or
   unreachable one through its own command watchdog). Garbage frames (unknown
   ids, wrong lengths, non-finite values, extended ids, foreign RTRs) never
   fault and are each counted in their class (a frame on our own command ids that we
   did not send is a foreign command, a fault: test_foreign_frames.py).
"""


from __future__ import annotations

import math
import os
import time
from collections.abc import Callable

import can
import numpy as np
import pytest

from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.clock import SimClock
from firmware_bridge.config import (
    CanConfig,
    VehicleConfig,
    load_vehicle,
)
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultKind
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig, TimedAction, make_sim_pair
from tests.support.can_env import udp_multicast_unusable, unique_udp_group, vcan0_unusable
from tests.support.link_contract import (
    CLOSED_LOOP,
    IDLE,
    NS,
    PROFILE,
    T_S,
    VEHICLE,
    LinkContract,
    ProcessDrives,
    rider_adc,
)

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

A_EMERGENCY_MPS2 = 3.0

class TestVirtualLink(LinkContract):
    INTERFACE = "virtual"
    REALTIME = False

    def channel(self) -> str:
        return f"link-contract-{os.getpid()}-{time.monotonic_ns()}"

    def start_drives(self, can_cfg: CanConfig, sched: Scheduler) -> Callable[[], None]:
        sim_bus = open_bus(can_cfg)
        pair = make_sim_pair(sim_bus, self.VEHICLE, rng=np.random.default_rng(0),
                             tick_rate_hz=500)
        pair.add_to(sched, order=10)
        return sim_bus.shutdown

class TestUdpMulticastLink(ProcessDrives):
    INTERFACE = "udp_multicast"

    def options(self) -> dict[str, object]:
        # udp_multicast binds the wildcard address: every group on one port hears the
        # others, so a port of our own keeps other runs on this host out of the test
        return {"port": 43000 + (os.getpid() + time.monotonic_ns()) % 20000}

    def channel(self) -> str:
        group = unique_udp_group(0x5147)
        why = udp_multicast_unusable(group)
        if why is not None:
            pytest.skip(f"udp_multicast unusable on this machine: {why}")
        return group

_NO_SOCKETCAN = vcan0_unusable()

@pytest.mark.socketcan
@pytest.mark.skipif(_NO_SOCKETCAN is not None, reason=f"socketcan: {_NO_SOCKETCAN}")
class TestSocketcanLink(ProcessDrives):
    """Run for real in the SocketCAN VM lane (scripts/vm-socketcan): qemu's software
    emulation costs ~100x native per frame, so the emulation vehicle's timing (50 Hz
    motion, 100 ms encoder period, wider watchdogs) and a later, longer lean (the drives
    come up later; the feedback window holds > 100 rows at 50 Hz; 1.4 s to stop)."""

    INTERFACE = "socketcan"
    VEHICLE = load_vehicle("qolo_vm")
    LEAN = (3.0, 6.2)
    END_S = 7.6
    MIN_ROWS = 40       # of 110 at 50 Hz: a guest on a busy host lost 45 of them
    SHUTDOWN_S = 1.0

    def channel(self) -> str:
        return "vcan0"

def test_socketcan_variant_is_skipped_with_a_reason_here() -> None:
    if _NO_SOCKETCAN is None:
        pytest.skip("this machine has AF_CAN: the socketcan contract runs for real")
    assert "AF_CAN" in _NO_SOCKETCAN or "vcan0" in _NO_SOCKETCAN

# -- 2. faults, in simulated time -----------------------------------------------------------
def _slow_feedback() -> VehicleConfig:
    return VEHICLE.model_copy(update={"drive": VEHICLE.drive.model_copy(
        update={"feedback_timeout_s": 0.5})})

class FaultRun:
    T0_S = 2.0

    def __init__(self, vehicle: VehicleConfig = VEHICLE, lean_until_s: float = 9.0) -> None:
        self.sched = Scheduler(SimClock())
        adc = rider_adc(vehicle, (1.2, lean_until_s), 0.6, 4.0)
        self.rig = Rig(vehicle, PROFILE, adc, self.sched)
        assert self.rig.sims is not None
        self.sims = self.rig.sims
        self.c = self.rig.controller
        self.injector = open_bus(self.rig.can_cfg)
        self.rows: list[tuple[float, int, float, float, int, int]] = []
        self._wired = False

    def _row(self, t: int) -> None:
        c = self.c
        self.rows.append((t / NS, int(c.state), c.cmd.v_mps, float(c.fault_latched),
                          self.sims.left.axis_state, self.sims.right.axis_state))

    def at(self, t_s: float, fn: Callable[[], None], text: str = "inject") -> None:
        self.rig.add_actions([TimedAction(round(t_s * NS), text, fn)])

    def run(self, t_s: float) -> None:
        if not self._wired:  # the rig's fault timeline task exists only if actions do
            self._wired = True
            self.rig.add_tasks()
            self.sched.add_task("rows", 500, self._row, order=45)
        self.sched.run(round(t_s * NS))

    def close(self) -> None:
        self.rig.shutdown(self.sched.clock.now_ns())
        self.injector.shutdown()

    def assert_safe_stop(self, bound_s: float, cause: tuple[FaultKind, str, str]) -> None:
        """A latched fault of ``cause`` (kind, subject, detail prefix) in time, then the stop."""
        c = self.c
        assert c.state == S.FAULT and c.fault_latched
        fc = c.fault_cause
        assert fc is not None and (fc.kind, fc.subject) == cause[:2], fc
        assert fc.detail.startswith(cause[2]), fc
        t_f = next(tr.t_ns for tr in c.transitions if tr.dst == S.FAULT) / NS
        assert self.T0_S <= t_f <= self.T0_S + bound_s + 1e-9, t_f
        arr = np.array(self.rows)
        t, v = arr[:, 0], arr[:, 2]
        i = int(np.searchsorted(t, t_f - 1e-9))
        v_f = v[i]
        assert v[i - 1] > 0.8  # it was driving
        i_zero = i + int(np.flatnonzero(v[i:] == 0.0)[0])
        assert t[i_zero] - t[i] <= v_f / A_EMERGENCY_MPS2 + T_S + 1e-9
        assert np.all(v[i_zero:] == 0.0) and np.all(arr[i:, 3] == 1.0)
        j = int(np.searchsorted(t, t[i_zero] + VEHICLE.drive.command_watchdog_s + 2 * T_S))
        assert j < t.size
        assert np.all(arr[j:, 4] == IDLE) and np.all(arr[j:, 5] == IDLE), "drives not IDLE"

Cause = tuple[FaultKind, str, str]  # kind, subject, detail prefix

def _make(kind: str) -> tuple[VehicleConfig, Callable[[FaultRun], None], float, Cause]:
    d, K = VEHICLE.drive, FaultKind
    if kind == "drive_silent":
        return VEHICLE, lambda r: r.sims.set_fault("silent", "left"), \
            d.feedback_timeout_s + 2 * T_S, (K.DRIVE_FEEDBACK_MISSING, "left", "node 0")
    if kind == "drive_no_feedback":
        return VEHICLE, lambda r: r.sims.set_fault("no_feedback", "right"), \
            d.feedback_timeout_s + 2 * T_S, (K.DRIVE_FEEDBACK_MISSING, "right", "node 1")
    if kind == "drive_error":
        return VEHICLE, lambda r: r.sims.set_fault("error", "left", axis_error=0x20), \
            d.heartbeat_period_s + 2 * T_S, (K.DRIVE_ERROR, "left",
                                              "node 0, error 0x00000020 (DRV_FAULT)")
    if kind == "heartbeat_missing":
        return _slow_feedback(), lambda r: r.sims.set_fault("silent", "right"), \
            d.heartbeat_timeout_s + 2 * T_S, (K.DRIVE_HEARTBEAT_MISSING, "right", "node 1")
    if kind == "can_send_failure":
        return VEHICLE, lambda r: setattr(r.rig.link_bus, "failing", True), T_S, \
            (K.CAN_SEND_FAILED, "left", "Set_Input_Vel to node 0")
    if kind == "error_passive":
        return VEHICLE, lambda r: r.injector.send(_error_frame(0x004, 0x20)), T_S, \
            (K.CAN_ERROR_PASSIVE, "bus", "")
    if kind == "bus_off":
        return VEHICLE, lambda r: r.injector.send(_error_frame(0x040, 0)), T_S, \
            (K.CAN_BUS_OFF, "bus", "")
    raise AssertionError(kind)

def _error_frame(cls: int, ctrl: int) -> can.Message:
    """A SocketCAN error frame (linux/can/error.h): class in the id, controller byte 1."""
    return can.Message(arbitration_id=cls, is_error_frame=True, is_extended_id=False,
                       data=bytes([0, ctrl, 0, 0, 0, 0, 0, 0]))

FAULTS = ["drive_silent", "drive_no_feedback", "drive_error", "heartbeat_missing",
          "can_send_failure", "error_passive", "bus_off"]

@pytest.mark.parametrize("kind", FAULTS)
def test_each_fault_gives_the_safe_stop_and_a_latched_fault(kind: str) -> None:
    vehicle, inject, bound_s, cause = _make(kind)
    r = FaultRun(vehicle)
    r.at(r.T0_S, lambda: inject(r), kind)
    r.run(3.5)
    try:
        r.assert_safe_stop(bound_s, cause)
    finally:
        r.close()

def test_bus_off_latches_until_the_bus_recovers_and_a_reset_is_asked() -> None:
    r = FaultRun(lean_until_s=2.2)
    r.at(2.0, lambda: r.injector.send(_error_frame(0x040, 0)), "bus-off")
    r.at(3.0, lambda: r.injector.send(_error_frame(0x100, 0)), "restarted")
    r.run(2.9)
    try:
        assert r.c.state == S.FAULT and r.c.neutral and r.c.cmd.v_mps == 0.0
        assert not r.c.request_reset(r.sched.clock.now_ns())  # the bus is still off
        r.run(3.1)
        assert r.c.drives.bus_state() == can.BusState.ACTIVE
        assert r.c.request_reset(r.sched.clock.now_ns())
        r.run(3.4)
        assert r.c.state == S.WAIT_NEUTRAL and not r.c.fault_latched
    finally:
        r.close()

def _garbage(rng: np.random.Generator, n: int) -> tuple[list[can.Message], dict[str, int]]:
    """Frames that are not well-formed traffic of our drives, and the counter each hits."""
    ours_fb = [oc.arbitration_id(i, c) for i in (0, 1)
               for c in (oc.CMD_HEARTBEAT, oc.CMD_GET_ENCODER_ESTIMATES)]
    msgs: list[can.Message] = []
    # (frames on our drives' host-command ids are foreign commands, a fault:
    # tests/firmware_bridge/can/test_foreign_frames.py)
    expect = {"rx_unknown": 0, "rx_bad_length": 0, "rx_bad_value": 0, "rx_remote": 0,
              "rx_foreign": 0}
    for _ in range(n):
        k = int(rng.integers(0, 5))
        dlc = int(rng.integers(0, 9))
        data = rng.integers(0, 256, dlc, dtype=np.uint8).tobytes()
        if k == 0:  # foreign nodes 2..63, any command
            aid = int(rng.integers(2, 64)) << 5 | int(rng.integers(0, 32))
            msgs.append(can.Message(arbitration_id=aid, is_extended_id=False, data=data))
            expect["rx_unknown"] += 1
        elif k == 1:  # our feedback ids, wrong length
            dlc = int(rng.integers(0, 8))
            msgs.append(can.Message(arbitration_id=int(rng.choice(ours_fb)),
                                    is_extended_id=False, data=data[:dlc]))
            expect["rx_bad_length"] += 1
        elif k == 2:  # our encoder ids, non-finite velocity
            vel = [math.nan, math.inf, -math.inf][int(rng.integers(0, 3))]
            aid = oc.arbitration_id(int(rng.integers(0, 2)), oc.CMD_GET_ENCODER_ESTIMATES)
            msgs.append(can.Message(arbitration_id=aid, is_extended_id=False,
                                    data=oc.pack_encoder_estimates(0.0, vel)))
            expect["rx_bad_value"] += 1
        elif k == 3:  # extended ids
            msgs.append(can.Message(arbitration_id=int(rng.integers(0, 2**29)),
                                    is_extended_id=True, data=data))
            expect["rx_unknown"] += 1
        else:  # foreign RTR
            aid = int(rng.integers(2, 64)) << 5 | int(rng.integers(0, 32))
            msgs.append(can.Message(arbitration_id=aid, is_extended_id=False,
                                    is_remote_frame=True, dlc=dlc))
            expect["rx_remote"] += 1
    return msgs, expect

def test_garbage_frames_are_counted_and_never_fault() -> None:
    r = FaultRun()
    msgs, expect = _garbage(np.random.default_rng(7), 3000)
    before: dict[str, int] = {}
    sent = {"i": 0}

    def burst(t: int) -> None:  # 30 garbage frames per motion tick over 0.2 s
        if t < round(r.T0_S * NS):
            return
        if not before:
            before.update(r.c.drives.counters.as_dict())
        for m in msgs[sent["i"]:sent["i"] + 30]:
            r.injector.send(m)
        sent["i"] += 30

    r.sched.add_task("garbage", 500, burst, order=7)
    r.run(3.5)
    try:
        assert sent["i"] >= len(msgs)
        assert r.c.state == S.DRIVING and not r.c.fault_latched
        assert r.c.cmd.v_mps > 0.8
        after = r.c.drives.counters.as_dict()
        for key, n in expect.items():
            assert after[key] - before[key] == n, (key, after[key] - before[key], n)
        assert r.c.drives.counters.rx_classified() == r.c.drives.counters.rx_frames
        assert all(d.axis_state == CLOSED_LOOP and d.axis_error == 0 for d in r.sims.drives)
    finally:
        r.close()

def test_send_failure_on_shutdown_is_reported_not_swallowed() -> None:
    r = FaultRun()
    r.run(1.0)
    r.rig.link_bus.failing = True
    with pytest.raises(CanLinkError, match="CAN send of Set_Input_Vel to drive left"):
        r.c.drives.stop(r.sched.clock.now_ns())
    r.rig.link_bus.failing = False
    r.close()
