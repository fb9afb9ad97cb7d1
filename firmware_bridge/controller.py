"""The vehicle controller: the state machine and its two periodic tasks.

``BOOT → WAIT_NEUTRAL → READY ⇄ DRIVING → FAULT``, plus ``CALIBRATING`` and
``ESTOP`` (docs/design.md, the safety chain). :meth:`Controller.intent_step` runs on
each ADC sample (:mod:`firmware_bridge.intent_trigger`; or at fixed intent ticks,
:meth:`Controller.intent_task`): ADC sample → sensor health → intent law → start
interlock → backward gate → hold-to-run → reference (v_ref, ω_ref).
:meth:`Controller.motion_task` runs at the motion rate (500 Hz): drive
feedback → link watchdog → limits → wheel speeds → one batch of CAN commands.

Time is the integer ``t_ns`` each task is called with (the scheduler's
deadline); the controller never reads a clock, so it runs the same in
simulated and wall-clock time. Every state change is recorded with its time,
a human ``reason`` and, for a fault, its typed
:class:`~firmware_bridge.faults.FaultCause` in :attr:`Controller.transitions`
(and passed to ``on_transition``).

A fault (sensor, link, drive, CAN send, start-up) latches: the command ramps
to zero at the emergency decelerations, then both drives are sent zero
velocity and IDLE. Only :meth:`Controller.request_reset` clears it, and only
while the rider is neutral and no fault condition is present; the drives are
then started again and the start interlock must be satisfied anew.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can

from firmware_bridge.adc import AdcSample, AdcSource
from firmware_bridge.can.protocol import DriveProtocol, DriveSide
from firmware_bridge.can.status import STATUS_FRAME_ID
from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.intent import Intent, IntentParams, intent_tick, thumb_pressures
from firmware_bridge.joystick import input_device
from firmware_bridge.safety import (
    BackwardGate,
    FaultLatch,
    LinkWatchdog,
    MotionLimiter,
    SensorHealth,
    StartInterlock,
)
from firmware_bridge.safety.health import seconds_to_ns
from firmware_bridge.safety.limits import LimitedCommand
from firmware_bridge.states import ControllerState
from firmware_bridge.transitions import TRANSITION_HISTORY, Transition, TransitionHistory

S = ControllerState
_ZERO_INTENT = Intent(0.0, 0.0, 0.0, 0.0, False)
_ZERO_CMD = LimitedCommand(0.0, 0.0, 0.0, 0.0, 1.0)
_MOVING_STATES = (S.READY, S.DRIVING)
_STOPPING_STATES = (S.FAULT, S.ESTOP)
# Module constants for the 500 Hz path (saves the enum class attribute lookups).
_BOOT, _READY, _DRIVING, _CALIBRATING = S.BOOT, S.READY, S.DRIVING, S.CALIBRATING
_BUS_OFF, _BUS_PASSIVE = can.BusState.ERROR, can.BusState.PASSIVE


_ESTOP_CAUSE = FaultCause(FaultKind.ESTOP_REQUESTED, detail="emergency stop requested")


def send_failure_cause(err: CanLinkError) -> FaultCause:
    """The typed cause of a failed send (``CAN_SEND_FAILED``)."""
    if err.cause is not None:
        return err.cause
    return FaultCause(FaultKind.CAN_SEND_FAILED, "bus", detail=" ".join(str(err).split()))



class _AliveView:
    """A drive's link status with running and faulted masked: used to ask whether
    the link itself (heartbeat, feedback) is alive while the drive is idle."""

    __slots__ = ("_fb", "error_code", "error_name", "faulted", "running")

    def __init__(self, fb: object) -> None:
        self._fb = fb
        self.running = True
        self.faulted = False
        self.error_code = 0
        self.error_name = ""

    @property
    def heartbeat_t_ns(self) -> int | None:
        return self._fb.heartbeat_t_ns  # type: ignore[attr-defined,no-any-return]

    @property
    def feedback_t_ns(self) -> int | None:
        return self._fb.feedback_t_ns  # type: ignore[attr-defined,no-any-return]


class Controller:
    """The controller of one vehicle (one rider profile at a time).

    Args:
        vehicle: the validated vehicle file.
        profile: the rider's calibration profile.
        adc: the ADC source (real board driver or the bench's replay).
        drives: the drive protocol on the CAN bus.
        start_ns: power-up time, ns.
        on_transition: called with every :class:`Transition` as it happens.
        status: sends the controller's status frame after each motion tick
            (:class:`~firmware_bridge.can.status.StatusPublisher`), or None.
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        profile: RiderProfile,
        adc: AdcSource,
        drives: DriveProtocol,
        *,
        start_ns: int = 0,
        on_transition: Callable[[Transition], None] | None = None,
        status: Any = None,
    ) -> None:
        self.vehicle = vehicle
        self.params = IntentParams.from_config(vehicle, profile)
        self.profile = profile
        self.adc = adc
        self.drives = drives
        self.health = SensorHealth.from_config(vehicle)
        #: the input-device seam: None reads the torso bar (intent law), else a joystick
        self.joystick = input_device(vehicle)
        self.interlock = (StartInterlock.from_config(vehicle) if self.joystick is None
                          else self.joystick.start_interlock())
        self.gate = BackwardGate.from_config(vehicle)
        self.limiter = MotionLimiter.from_config(vehicle)
        self.watchdog = LinkWatchdog.from_config(vehicle, start_ns)
        #: until this time (ns) no sample yet is a wait, not a missing stream
        self.first_sample_by_ns = start_ns + seconds_to_ns(vehicle.safety.first_sample_timeout_s)
        self.latch = FaultLatch()
        self.on_transition = on_transition
        self._p_neutral = (vehicle.intent.p_neutral if self.joystick is None
                           else self.joystick.p_neutral)
        # another controller's status frame on our bus is a second master (its own cause)
        drives.watch_id(STATUS_FRAME_ID, FaultKind.CAN_SECOND_CONTROLLER)
        self._fb_left = drives.feedback(DriveSide.LEFT)
        self._fb_right = drives.feedback(DriveSide.RIGHT)
        self._alive = (_AliveView(self._fb_left), _AliveView(self._fb_right))

        self.state: ControllerState = S.BOOT
        self.status = status
        self.transitions = TransitionHistory(
            [Transition(start_ns, S.BOOT, S.BOOT, "power-up")], maxlen=TRANSITION_HISTORY)
        # Outputs of the latest ticks, read by recorders and traces.
        self.sample: AdcSample | None = None
        self.intent: Intent = _ZERO_INTENT
        self.thumbs: tuple[float, float] = (0.0, 0.0)
        self.v_ref_mps = 0.0
        self.omega_ref_radps = 0.0
        self.gate_open = False
        self.neutral = False
        self.cmd: LimitedCommand = _ZERO_CMD
        self.cmd_frames: tuple[int, int] = (0, 0)
        self.sample_age_ns = 0
        #: no sample yet, within the first-sample wait (:meth:`intent_step`)
        self.waiting_for_sample = False
        self._send_failures = 0
        #: foreign frames (``rx_foreign``) already turned into a fault
        self._foreign_seen = drives.counters.rx_foreign
        self._stall_ns = seconds_to_ns(vehicle.motion.stall_s)
        self._last_motion_ns: int | None = None
        self._drives_idle = False
        self._idle_calibration = False
        self._startup_failed = False

    # State changes -----------------------------------------------------------
    def _go(self, t_ns: int, dst: ControllerState, reason: str,
            fault: FaultCause | None = None) -> None:
        if dst == self.state:
            return
        tr = Transition(t_ns, self.state, dst, reason, fault)
        self.state = dst
        self.transitions.append(tr)
        if self.on_transition is not None:
            self.on_transition(tr)

    def trip(self, cause: FaultCause, t_ns: int) -> None:
        """Latch a fault (first cause kept) and start the controlled stop."""
        self.latch.trip(cause, t_ns)
        self.v_ref_mps = self.omega_ref_radps = 0.0
        self.gate.reset()
        if self.state not in _STOPPING_STATES:
            self._go(t_ns, S.FAULT, str(cause), cause)

    def estop(self, t_ns: int, cause: FaultCause = _ESTOP_CAUSE) -> None:
        """Emergency stop: Estop to both drives (they disarm at once), latched."""
        self.latch.trip(cause, t_ns)
        self.v_ref_mps = self.omega_ref_radps = 0.0
        self.gate.reset()
        try:
            self.drives.estop(t_ns)
        except CanLinkError:
            self._send_failures += 1
        self._drives_idle = True
        self._go(t_ns, S.ESTOP, str(cause), cause)

    def request_reset(self, t_ns: int) -> bool:
        """Ask to clear a latched fault (FAULT or ESTOP).

        Accepted only when the command has ramped to zero, the rider is neutral
        (P < p_neutral) and no fault condition is present now; the drives are
        then started again (BOOT) and neutral must be held anew.

        Returns:
            True if the fault was cleared (or none was latched).
        """
        if self.state not in _STOPPING_STATES:
            return not self.latch.latched
        stopped = self.cmd.v_mps == 0.0 and self.cmd.omega_radps == 0.0
        # A failing bus (error-passive, bus-off) is a present fault condition too.
        active = self._sensor_cause(t_ns) is not None or self.watchdog.check(
            t_ns, self._alive[0], self._alive[1], **self._bus_flags()) is not None
        if not stopped or not self.latch.request_reset(t_ns, neutral=self.neutral,
                                                       fault_active=active):
            return False
        self.limiter.reset()
        self.gate.reset()
        self.interlock.reset(t_ns)
        self.health.reset()
        self.drives.reset_startup()
        self._drives_idle = False
        self._idle_calibration = False
        self._startup_failed = False
        self._send_failures = 0
        self._go(t_ns, S.BOOT, "fault reset (neutral seen, reset requested)")
        return True

    def begin_calibration(self, t_ns: int, *, idle_drives: bool = False) -> bool:
        """Enter CALIBRATING (only from WAIT_NEUTRAL or READY, at standstill).

        ``idle_drives``: the next motion tick sends zero velocity and IDLE to both drives
        and CALIBRATING then only watches the link (heartbeat and feedback, the bus); the
        drives start again (BOOT) when the calibration ends. Otherwise they are kept
        fed with zero velocity.
        """
        if self.state not in (S.WAIT_NEUTRAL, S.READY) or self.cmd.v_mps or self.cmd.omega_radps:
            return False
        self._idle_calibration = idle_drives
        self._go(t_ns, S.CALIBRATING, "calibration started")
        return True

    def end_calibration(self, t_ns: int, profile: RiderProfile | None) -> None:
        """Leave CALIBRATING, with a new profile if one was made (None keeps the old)."""
        if self.state != S.CALIBRATING:
            return
        if profile is not None:
            self.params = IntentParams.from_config(self.vehicle, profile)
            self.profile = profile
        self.interlock.reset(t_ns)
        why = "calibration ended" if profile else "calibration aborted"
        if self._idle_calibration:  # the drives were sent IDLE: start them again
            self._idle_calibration = False
            self.drives.reset_startup()
            self._drives_idle = False
            self._go(t_ns, S.BOOT, f"{why} (drives starting)")
            return
        self._go(t_ns, S.WAIT_NEUTRAL, why)

    # The intent step -------------------------------------------------------------
    def _sensor_cause(self, t_ns: int) -> FaultCause | None:
        return self.health.check_sample(self.adc.read(t_ns), t_ns)

    def intent_task(self, t_ns: int) -> None:
        """One fixed-rate intent tick at ``t_ns``: :meth:`intent_step` on the newest
        sample (``intent.trigger: fixed_rate``)."""
        self.intent_step(self.adc.read(t_ns), t_ns)

    def intent_step(self, sample: AdcSample | None, t_ns: int) -> None:
        """One intent step at ``t_ns`` on ``sample`` (the source's newest, or None):
        health → intent → gate → reference. Without any sample yet, until
        :attr:`first_sample_by_ns` (power-up + ``safety.first_sample_timeout_s``) the
        controller waits (:attr:`waiting_for_sample`); after it, the stream is missing
        (``SENSOR_NO_SAMPLE``)."""
        self._check_stall(t_ns, judge=self.state != S.BOOT)
        cause = self.health.check_sample(sample, t_ns)
        if sample is not None:
            self.sample = sample
        self.waiting_for_sample = sample is None and t_ns <= self.first_sample_by_ns
        if cause is not None:
            self.intent = _ZERO_INTENT
            self.neutral = False
            if (self.state not in _STOPPING_STATES and self.state != S.BOOT
                    and not self.waiting_for_sample):
                self.trip(cause, t_ns)
            return
        assert sample is not None  # health passed
        joystick = self.joystick
        if joystick is None:
            params = self.params
            intent = intent_tick(sample.values, params)
            tl, tr = thumb_pressures(sample.values, params)
        else:
            intent, tl, tr = joystick.read(sample.values)
        self.intent = intent
        self.thumbs = (tl, tr)
        self.neutral = intent.pressure < self._p_neutral
        state = self.state
        if state == S.WAIT_NEUTRAL and self.interlock.update(intent.pressure, t_ns):
            self._go(t_ns, S.READY, "neutral held (start interlock satisfied)")
            state = S.READY
        if state not in _MOVING_STATES:
            # Nothing may start from a press made before READY: the gate stays closed
            # and a thumb held into READY must be released and pressed again.
            self.gate.reset()
            self.gate_open = False
            self.v_ref_mps = self.omega_ref_radps = 0.0
            return
        cmd = self.cmd
        gated = self.gate.update(t_ns, tl, tr, intent.v_mps, intent.omega_radps,
                                 intent.pressure, cmd.v_mps, cmd.omega_radps)
        self.gate_open = gated.open
        v, w = gated.v_ref_mps, gated.omega_ref_radps
        if not intent.active and gated.thumbs_pressed < 2:  # hold-to-run
            v = w = 0.0
        self.v_ref_mps, self.omega_ref_radps = v, w
        if state == S.READY and (v != 0.0 or w != 0.0):
            self._go(t_ns, S.DRIVING, "rider intent")

    # The motion task (500 Hz) -------------------------------------------------------------
    def motion_task(self, t_ns: int) -> None:
        """One motion tick at ``t_ns``: feedback → watchdog → limits → CAN batch,
        then the status frame when one is due."""
        self._motion(t_ns)
        if self.status is not None:
            self.status.tick(self, t_ns)

    def _motion(self, t_ns: int) -> None:
        drives = self.drives
        state = self.state
        self._check_stall(t_ns, judge=state != _BOOT)
        self.cmd_frames = (0, 0)
        if state == _BOOT:
            self._boot_step(t_ns)
            return
        drives.poll(t_ns)
        if drives.counters.rx_foreign != self._foreign_seen:
            self._foreign(t_ns)
            return
        if state in _STOPPING_STATES:
            self._stop_step(t_ns)
            return
        if state == _CALIBRATING and self._idle_calibration:
            self._idle_step(t_ns)
            return
        if state in _MOVING_STATES:
            v, w = self.v_ref_mps, self.omega_ref_radps
        else:
            v = w = 0.0
        # The bus state is read every tick (no bus-off detection latency);
        # same flags as _bus_flags(), without building a dict.
        bus = drives.bus_state()
        bus_off, passive = bus == _BUS_OFF, bus == _BUS_PASSIVE
        cause = self.watchdog.check(
            t_ns, self._fb_left, self._fb_right, send_failures=self._send_failures,
            bus_off=bus_off, error_passive=passive)
        if cause is not None:
            self._send_failures = 0
            self.trip(cause, t_ns)
            self._stop_step(t_ns)
            return
        cmd = self.limiter.step(v, w)
        self._send_failures = 0
        self.cmd = cmd
        sample = self.sample
        if sample is not None:
            self.sample_age_ns = t_ns - sample.t_ns
        try:
            drives.command(cmd.left_radps, cmd.right_radps, t_ns)
        except CanLinkError as err:
            self._send_failures += 1
            self.trip(send_failure_cause(err), t_ns)
            return
        self.cmd_frames = (1, 1)
        if state == _DRIVING and cmd.v_mps == 0.0 and cmd.omega_radps == 0.0 and (
                self.v_ref_mps == 0.0 and self.omega_ref_radps == 0.0):
            self._go(t_ns, _READY, "released, stopped")

    def _check_stall(self, t_ns: int, *, judge: bool = True) -> None:
        """Called first by every intent and motion step: when none ran for longer than
        ``motion.stall_s`` (the process was stopped or starved; the motion loop runs
        every motion period) latch ``CONTROLLER_STALLED`` (value: the gap, s) before this
        step uses what it knew; the motion tick then does the controlled stop. In BOOT
        (``judge`` False) the step's time is noted but a gap is not judged: while the
        drives start the command is zero and a slow start-up is the drives' check."""
        last, self._last_motion_ns = self._last_motion_ns, max(t_ns, self._last_motion_ns or t_ns)
        gap = t_ns - last if last is not None else 0
        if judge and gap > self._stall_ns and not self.latch.latched:
            self.trip(FaultCause(FaultKind.CONTROLLER_STALLED, "motion", gap / 1e9,
                                 self._stall_ns / 1e9, "s", "no step ran"), t_ns)

    def _foreign(self, t_ns: int) -> None:
        """Another node sent on our command ids (``CAN_FOREIGN_COMMAND``) or another
        controller's status frame is on the bus (``CAN_SECOND_CONTROLLER``): latch it (the
        latest such frame's id, data and time) unless a fault is latched already, then
        the controlled stop, as for a drive fault."""
        drives = self.drives
        self._foreign_seen = drives.counters.rx_foreign
        frame = drives.foreign_last
        if frame is not None and not self.latch.latched:
            self.trip(frame.cause(), t_ns)
        self._stop_step(t_ns)

    def _bus_flags(self) -> dict[str, bool]:
        """python-can reports bus-off as ``BusState.ERROR``, error-passive as ``PASSIVE``."""
        st = self.drives.bus_state()
        return {"bus_off": st == _BUS_OFF, "error_passive": st == _BUS_PASSIVE}

    def _boot_step(self, t_ns: int) -> None:
        try:
            status = self.drives.startup_step(t_ns)
        except CanLinkError as err:
            # _stop_step still tries zero velocity + IDLE once (a drive may be up)
            self.trip(send_failure_cause(err), t_ns)
            return
        if status.ready:
            self.watchdog.restart(t_ns)
            self.interlock.reset(t_ns)
            self._go(t_ns, S.WAIT_NEUTRAL, "drives up (closed-loop control)")
        elif status.failed:
            # The drive that did come up is in closed-loop control: send it zero
            # velocity and IDLE (_stop_step) instead of leaving it to its own watchdog.
            self._startup_failed = True
            self.trip(status.cause or FaultCause(FaultKind.DRIVE_STARTUP_FAILED,
                                                 detail=status.message), t_ns)
        else:
            # Keep the drives' own command watchdogs fed while they come up.
            try:
                self.drives.command(0.0, 0.0, t_ns)
            except CanLinkError as err:
                self.trip(send_failure_cause(err), t_ns)
                return
            self.cmd_frames = (1, 1)

    def _idle_step(self, t_ns: int) -> None:
        """CALIBRATING with the drives held IDLE: zero velocity and IDLE once, then only
        the link is watched (a drive idle is no fault; a silent one is)."""
        cause = self.watchdog.check(t_ns, self._alive[0], self._alive[1],
                                    send_failures=self._send_failures, **self._bus_flags())
        if cause is not None:
            self._send_failures = 0
            self.trip(cause, t_ns)
            self._stop_step(t_ns)
            return
        if self._drives_idle:
            return
        try:
            self.drives.stop(t_ns)
        except CanLinkError as err:
            self._send_failures += 1
            self.trip(send_failure_cause(err), t_ns)
            return
        self._drives_idle = True
        self.cmd_frames = (1, 1)

    def _stop_step(self, t_ns: int) -> None:
        """Controlled stop at the emergency decelerations, then drives to idle."""
        cmd = self.limiter.step(0.0, 0.0, emergency=True)
        self.cmd = cmd
        if self._drives_idle:
            return
        try:
            if cmd.v_mps == 0.0 and cmd.omega_radps == 0.0:
                self.drives.stop(t_ns)
                self._drives_idle = True
                self.cmd_frames = (1, 1)
            else:
                self.drives.command(cmd.left_radps, cmd.right_radps, t_ns)
                self.cmd_frames = (1, 1)
        except CanLinkError:
            self._send_failures += 1
            if cmd.v_mps == 0.0 and cmd.omega_radps == 0.0:
                self._drives_idle = True  # nothing more we can do on this bus

    # Introspection -----------------------------------------------------------------
    @property
    def fault_latched(self) -> bool:
        return self.latch.latched

    @property
    def fault_cause(self) -> FaultCause | None:
        """The typed cause of the latched fault (the first one), or None."""
        return self.latch.cause

    @property
    def startup_failed(self) -> bool:
        """True once the drives' start-up failed (a drive that did not come up, or whose
        configuration it refused: ``DRIVE_STARTUP_FAILED``, ``DRIVE_SDO_ABORT``,
        ``DRIVE_MODE_MISMATCH``, ``DRIVE_IDENTITY_MISMATCH``); the latched fault is its
        cause. False again after an accepted reset."""
        return self._startup_failed

    @property
    def drives_idle(self) -> bool:
        """True once a stop has sent zero velocity and IDLE (or Estop) to the drives."""
        return self._drives_idle

