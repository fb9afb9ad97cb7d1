"""The drive link contract: one suite of behaviours every drive protocol on every bus
backend must show (start-up, commands, the stop sequence, feedback), after python-can's
back2back tests. A test class subclasses :class:`LinkContract` (or :class:`ProcessDrives`
for drives simulated in another process) and sets only class attributes."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

import can
import numpy as np
import pytest
import yaml

from firmware_bridge.can import make_drive_protocol
from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.protocol import DriveProtocol, DriveSide
from firmware_bridge.clock import SimClock, WallClock
from firmware_bridge.config import (
    CanConfig,
    VehicleConfig,
    load_vehicle_and_profile,
    nominal_profile_path,
)
from firmware_bridge.controller import Controller
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.riders.contact import RiderModel, load_rider
from hil.scenario.replay_adc import ReplayAdc, sample_times_ns
from tests.support.host_stall import rerun_if_stalled
from tests.support.processes import end, make_realtime, realtime_here, start

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")

#: the cross-process runs share this machine's two cores with the test process and
#: UDP may stall under load: their watchdog bounds are relaxed (the contract, not
#: the timing, is under test here; the bounds are tested in simulated time)
RELAXED = VEHICLE.model_copy(update={"drive": VEHICLE.drive.model_copy(update={
    "command_watchdog_s": 0.5, "heartbeat_timeout_s": 1.0, "feedback_timeout_s": 0.5,
    "startup_timeout_s": 5.0})})

NS = 1_000_000_000
#: SCHED_FIFO priority of a real-time run and of the drive-sim process, where permitted
RT_PRIORITY = 20

T_S = 0.002

IDLE = int(oc.AxisState.IDLE)

CLOSED_LOOP = int(oc.AxisState.CLOSED_LOOP_CONTROL)

def rider_adc(vehicle: VehicleConfig, lean: tuple[float, float], pressure: float,
              duration_s: float) -> ReplayAdc:
    """Neutral, then a straight forward lean over ``lean`` (s), then neutral."""
    t = sample_times_ns(1000, round(duration_s * NS) + NS)
    ts = t / NS
    pr = np.where((ts >= lean[0]) & (ts < lean[1]), pressure, 0.0)
    rider = RiderModel(vehicle, load_rider("nominal"), np.random.default_rng(1))
    return ReplayAdc(vehicle.channels, t, rider.channels(np.zeros(t.size), pr))

# -- 1. the contract, once for every backend ----------------------------------------------
class LinkContract:
    INTERFACE: ClassVar[str]
    VEHICLE: ClassVar[VehicleConfig] = VEHICLE
    REALTIME: ClassVar[bool] = True
    LEAN: ClassVar[tuple[float, float]] = (1.6, 3.4)
    END_S: ClassVar[float] = 4.2
    #: motion ticks needed in the steady window (a stalled wall-clock loop skips ticks)
    MIN_ROWS: ClassVar[int] = 100
    #: how long the drives get to report IDLE after the stop (s)
    SHUTDOWN_S: ClassVar[float] = 0.3
    #: the command is zero this long after the release (the ramp from ~1.1 m/s at
    #: 1.5 m/s^2 takes 0.75 s of motion ticks)
    STOP_S: ClassVar[float] = 1.0

    def start_drives(self, can_cfg: CanConfig, sched: Scheduler) -> Callable[[], None]:
        """Bring up the two drives on ``can_cfg``; returns their cleanup."""
        raise NotImplementedError

    def channel(self) -> str:
        raise NotImplementedError

    def options(self) -> dict[str, object]:
        """python-can interface options of the contract's bus (none by default)."""
        return {}

    @staticmethod
    def idle(drives: DriveProtocol, side: DriveSide) -> bool:
        """The drive reports it is not driving (ODrive: not running and its heartbeat
        says IDLE; a CiA 402 subclass: not running)."""
        return (not drives.feedback(side).running
                and drives.axis_state(side) == IDLE)  # type: ignore[attr-defined]

    def test_startup_driving_feedback_shutdown(self) -> None:
        # simulated time, or the VM lane's emulated guest: one session (under emulation the
        # witness would see a stall in every gap and be load on the guest itself)
        if not self.REALTIME or os.environ.get("QOLO_VM_LANE") == "1":
            self._session()
            return

        def attempt(_: int) -> AssertionError | None:
            try:
                self._session()
            except AssertionError as e:
                return e
            return None

        # a real-time run: a failure while the host stalled the witness is run once more,
        # from new drives (under load a stall of the host stops the loop past a bound)
        failure = rerun_if_stalled(attempt, lambda e: e is None,
                                   f"the link contract on {self.INTERFACE}")
        if failure is not None:
            raise failure

    def _session(self) -> None:
        """One session: drives started, the contract run on a bus of its own, the drives
        and the bus ended."""
        can_cfg = CanConfig(interface=self.INTERFACE, channel=self.channel(), bitrate=500_000,
                            options=self.options())
        clock = WallClock(self.VEHICLE.motion.wall_spin_ns) if self.REALTIME else SimClock()
        sched = Scheduler(clock)
        cleanup = self.start_drives(can_cfg, sched)
        bus = open_bus(can_cfg)
        try:
            self._contract(bus, sched)
        finally:
            bus.shutdown()
            cleanup()

    def _contract(self, bus: can.BusABC, sched: Scheduler) -> None:
        vehicle = self.VEHICLE
        drives = make_drive_protocol(vehicle, bus)
        adc = rider_adc(vehicle, self.LEAN, 0.6, self.END_S)
        c = Controller(vehicle, PROFILE, adc, drives)
        fb = (drives.feedback(DriveSide.LEFT), drives.feedback(DriveSide.RIGHT))
        rows: list[tuple[float, int, float, float, float, float, float]] = []
        running = {"on": True}

        def motion(t: int) -> None:
            if running["on"]:
                c.motion_task(t)
                rows.append((t / NS, int(c.state), c.cmd.v_mps, c.cmd.left_radps,
                             c.cmd.right_radps, fb[0].wheel_radps, fb[1].wheel_radps))
            else:
                drives.poll(t)

        def intent(t: int) -> None:
            if running["on"]:
                c.intent_task(t)

        sched.add_task("intent", vehicle.intent.rate_hz, intent, order=20)
        sched.add_task("motion", vehicle.motion.rate_hz, motion, order=30)
        # in real time: SCHED_FIFO where permitted, as the program runs (--rt-priority);
        # at normal priority a loaded machine starves the loop past the drives' watchdog
        with realtime_here(RT_PRIORITY) if self.REALTIME else contextlib.nullcontext():
            sched.run(round(self.END_S * NS))
        states = [tr.dst for tr in c.transitions]
        assert states[:5] == [S.BOOT, S.WAIT_NEUTRAL, S.READY, S.DRIVING, S.READY], (
            [(tr.t_ns / NS, tr.dst.name, tr.reason) for tr in c.transitions])
        assert not c.fault_latched
        arr = np.array(rows)
        t, v = arr[:, 0], arr[:, 2]
        assert v.max() > 1.0 and np.all(v >= 0.0)
        win = (t > self.LEAN[0] + 1.0) & (t < self.LEAN[1])
        assert win.sum() > self.MIN_ROWS
        for cmd_i, meas_i in ((3, 5), (4, 6)):
            cmd, meas = arr[win, cmd_i], arr[win, meas_i]
            assert np.all(np.abs(meas - cmd) <= 0.05 * np.abs(cmd) + 0.3), (
                f"feedback does not follow: max error {np.abs(meas - cmd).max():.3f} rad/s")
            assert np.abs(cmd).min() > 5.0  # really driving (~1.1 m/s: 7.4 rad/s)
        assert np.all(arr[t > self.LEAN[1] + self.STOP_S, 2] == 0.0)  # released: stopped
        # shutdown: zero velocity then IDLE; the drives' heartbeats report IDLE
        running["on"] = False
        now = sched.clock.now_ns()
        drives.stop(now)
        sched.run(now + round(self.SHUTDOWN_S * NS))
        assert self.idle(drives, DriveSide.LEFT) and self.idle(drives, DriveSide.RIGHT)
        assert fb[0].heartbeat_t_ns is not None and fb[0].heartbeat_t_ns > now
        assert drives.counters.rx_bad_length == drives.counters.rx_unknown == 0

    def test_own_frames_handed_back_are_logged_and_counted_once(self) -> None:
        """A bus that hands this host its own frames back (``udp_multicast`` always,
        the others with ``receive_own_messages``): the drive commands and the controller's
        status frame reach the log once (when sent), and come back as ``rx_echo``, never
        as ``rx_unknown``."""
        from firmware_bridge.can.status import StatusPublisher

        can_cfg = CanConfig(interface=self.INTERFACE, channel=self.channel(), bitrate=500_000,
                            options=self.options())
        logged: list[can.Message] = []
        bus = open_bus(can_cfg, receive_own_messages=True)
        try:
            drives = make_drive_protocol(self.VEHICLE, bus, log=logged.append)
            def sent_status(msg: can.Message) -> None:   # as the program wires it
                logged.append(msg)
                drives.note_sent(msg)
            status = StatusPublisher(bus, 1, log=sent_status)
            c = Controller(self.VEHICLE, PROFILE, rider_adc(self.VEHICLE, (1.0, 2.0), 0.0, 1.0),
                           drives)
            drives.command(1.0, -1.0, 0)
            status.send_now(c, 0)
            sent = [(m.arbitration_id, bytes(m.data)) for m in logged]
            assert len(sent) == drives.counters.tx_frames + 1
            deadline = time.monotonic() + 2.0
            while drives.counters.rx_echo < len(sent) and time.monotonic() < deadline:
                drives.poll(1_000_000)
                time.sleep(0.01)
        finally:
            bus.shutdown()
        assert [(m.arbitration_id, bytes(m.data)) for m in logged] == sent   # logged once
        n = drives.counters
        assert n.rx_unknown == 0, n.as_dict()
        assert n.rx_echo == len(sent), n.as_dict()   # every one of them came back


class ProcessDrives(LinkContract):
    """``hil drive-sim`` in its own process, real time."""

    VEHICLE = RELAXED

    def start_drives(self, can_cfg: CanConfig, sched: Scheduler) -> Callable[[], None]:
        folder = Path(tempfile.mkdtemp(prefix="link-vehicle-"))
        vehicle_file = folder / "qolo_relaxed.yaml"
        data = self.VEHICLE.model_dump(mode="json")
        data["nominal_profile"] = str(nominal_profile_path(self.VEHICLE.name))
        vehicle_file.write_text(yaml.safe_dump(data, sort_keys=False))
        args = ["drive-sim", "--interface", self.INTERFACE, "--channel", str(can_cfg.channel),
                "--vehicle", str(vehicle_file), "--duration", "60", "--status-period", "30",
                "--protocol", self.VEHICLE.drive.protocol]
        for key, value in can_cfg.options.items():
            args += ["--can-option", f"{key}={value}"]
        proc = None
        for entry in (["-m", "hil.cli.main"], ["-m", "hil.cli.drive_sim"]):
            proc = start([sys.executable, *entry, *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
            assert proc.stdout is not None
            line = proc.stdout.readline()  # "drive-sim: ... (Ctrl-C to stop)" once running
            if line.startswith("drive-sim:"):
                make_realtime(proc.pid, RT_PRIORITY)   # where permitted, as the bench does
                break
            end(proc, signal.SIGKILL)
            proc = None
        if proc is None:
            pytest.fail("hil drive-sim did not start (neither hil.cli.main nor the module)")

        def cleanup() -> None:
            assert proc is not None
            end(proc, grace_s=10.0)   # SIGTERM: drive-sim's own clean exit, then SIGKILL
            shutil.rmtree(folder, ignore_errors=True)
            assert proc.returncode == 0, f"drive-sim exited {proc.returncode}"
        return cleanup
