"""The drive protocol seam: one small interface, one class per real protocol.

The controller talks to its two wheel drives only through :class:`DriveProtocol`
(implementations live in packages under ``firmware_bridge/can/``, e.g.
``firmware_bridge.can.odrive``; :func:`firmware_bridge.can.make_drive_protocol`
picks one from ``vehicle.drive.protocol``). Nothing outside those packages knows
a protocol's states, ids or error bits: feedback is protocol-neutral
(:class:`DriveFeedback`), and faults are typed causes
(:class:`~firmware_bridge.faults.FaultCause`).

Frames are built by pure builders (``make_*``: no I/O, no clock) and sent by one
:meth:`DriveProtocol.send_batch` per tick, so their bytes are tested without a
bus. Time is always an argument (``now_ns``, integer nanoseconds since the run
started); no implementation reads a clock, so simulated time works.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from enum import StrEnum

import can

from firmware_bridge.can.frame import Frame
from firmware_bridge.faults import FaultCause


class DriveSide(StrEnum):
    """Which wheel a drive turns."""

    LEFT = "left"
    RIGHT = "right"


@dataclass(slots=True)
class DriveFeedback:
    """What is known about one drive, in protocol-neutral terms; updated in place
    by :meth:`DriveProtocol.poll`.

    Times are the ``now_ns`` of the poll that received the frame (not the frame's
    own timestamp); ``None`` until the first such frame.

    Attributes:
        node_id: the drive's node id on the bus.
        running: in closed-loop velocity control (ODrive CLOSED_LOOP_CONTROL,
            CiA 402 "Operation enabled").
        faulted: the drive reports a fault (ODrive axis error != 0, CiA 402 Fault).
        error_code: the protocol's own error code (ODrive axis error bits,
            CiA 402 EMCY / 603Fh code); 0 when none.
        error_name: its name per the vendor's tables ("" when none).
        heartbeat_t_ns: ``now_ns`` of the poll that got the last heartbeat.
        feedback_t_ns: ``now_ns`` of the poll that got the last speed feedback.
        wheel_radps: measured wheel speed, rad/s, wheel frame, sign applied.
    """

    node_id: int
    running: bool = False
    faulted: bool = False
    error_code: int = 0
    error_name: str = ""
    heartbeat_t_ns: int | None = None
    feedback_t_ns: int | None = None
    wheel_radps: float = 0.0


@dataclass(slots=True)
class LinkCounters:
    """Frame counters of one protocol instance (monotonic, never reset); the
    names are protocol-neutral.

    Every received frame is counted once in ``rx_frames`` and exactly once in one
    class: ``rx_frames == rx_heartbeat + rx_feedback + rx_emergency + rx_unknown
    + rx_bad_length + rx_bad_value + rx_error_frames + rx_remote + rx_echo``.
    """

    tx_frames: int = 0       # frames handed to the bus successfully
    tx_errors: int = 0       # frames whose send raised can.CanError
    rx_frames: int = 0       # every frame received
    rx_heartbeat: int = 0    # accepted heartbeats of our drives
    rx_feedback: int = 0     # accepted speed feedback of our drives
    rx_emergency: int = 0    # accepted emergency messages of our drives (CANopen EMCY)
    rx_unknown: int = 0      # foreign node, unknown command, extended id, CAN FD
    rx_bad_length: int = 0   # known frame with the wrong DLC
    rx_bad_value: int = 0    # right length but a value that cannot be (non-finite float)
    rx_error_frames: int = 0  # CAN error frames
    rx_remote: int = 0       # remote (RTR) frames not sent by us
    rx_echo: int = 0         # host-to-drive frames (our own, echoed back)
    rx_recv_errors: int = 0  # bus.recv() raised (undecodable datagram, closed bus)

    def as_dict(self) -> dict[str, int]:
        """All counters by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def rx_classified(self) -> int:
        """Sum of the per-class rx counters (equals ``rx_frames``)."""
        return (self.rx_heartbeat + self.rx_feedback + self.rx_emergency + self.rx_unknown
                + self.rx_bad_length + self.rx_bad_value + self.rx_error_frames
                + self.rx_remote + self.rx_echo)


class StartupPhase(StrEnum):
    IN_PROGRESS = "in_progress"
    READY = "ready"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class StartupStatus:
    """Result of one :meth:`DriveProtocol.startup_step`.

    ``message`` is empty while in progress and when ready; when failed it names
    every drive that did not come up, e.g.
    ``"drive right (node 1): no heartbeat within 2.0 s"``. ``cause`` is the typed
    cause of a failure (kind ``DRIVE_STARTUP_FAILED``, subject the first drive
    that did not come up, detail its node and why), else None.
    """

    phase: StartupPhase
    message: str = ""
    cause: FaultCause | None = None

    @property
    def ready(self) -> bool:
        return self.phase is StartupPhase.READY

    @property
    def failed(self) -> bool:
        return self.phase is StartupPhase.FAILED

    @property
    def done(self) -> bool:
        return self.phase is not StartupPhase.IN_PROGRESS


class DriveProtocol(ABC):
    """Two wheel drives behind one CAN protocol.

    Builders (``make_*``) are pure: no I/O, no clock; they return the frames of
    one action (an implementation may reuse the frames of its hot-path builder
    from call to call, as the ODrive link does for :meth:`make_command`).
    :meth:`send_batch` sends one tick's frames; :meth:`command`, :meth:`stop`,
    :meth:`estop` and :meth:`clear_errors` are build-then-send.

    Send failures raise :class:`~firmware_bridge.errors.CanLinkError` whose
    ``cause`` is a ``CAN_SEND_FAILED`` :class:`~firmware_bridge.faults.FaultCause`
    (the controller turns it into a latched fault); received garbage never
    raises, it is counted in :attr:`counters`.
    """

    counters: LinkCounters
    #: the last failing ``recv``'s error ("" when none)
    last_rx_error: str

    # Pure frame builders -------------------------------------------------------
    @abstractmethod
    def make_command(self, left_wheel_radps: float, right_wheel_radps: float) -> list[Frame]:
        """The frames of one tick's wheel velocity setpoints (rad/s at the wheel).

        Raises:
            ValueError: a setpoint is not finite or not representable.
        """

    @abstractmethod
    def make_stop(self) -> list[Frame]:
        """Zero velocity, then idle / disable / quick stop, to both drives."""

    @abstractmethod
    def make_estop(self) -> list[Frame]:
        """Emergency stop to both drives."""

    @abstractmethod
    def make_clear_errors(self) -> list[Frame]:
        """Clear the drives' errors (ODrive Clear_Errors, CiA 402 fault reset)."""

    # I/O ---------------------------------------------------------------------------
    @abstractmethod
    def send_batch(self, frames: Sequence[Frame], now_ns: int) -> None:
        """Send one tick's frames (timestamps set to ``now_ns``); every frame is
        attempted, then the first failure is raised.

        Raises:
            CanLinkError: a frame could not be sent (``cause`` names the drive).
        """

    def command(self, left_wheel_radps: float, right_wheel_radps: float, now_ns: int) -> None:
        """Send one tick's wheel velocity setpoints (rad/s at the wheel) as one batch.

        Raises:
            CanLinkError: a frame could not be sent.
            ValueError: a setpoint is not finite or not representable.
        """
        self.send_batch(self.make_command(left_wheel_radps, right_wheel_radps), now_ns)

    def stop(self, now_ns: int) -> None:
        """Zero velocity, then idle, on both drives; a later :meth:`startup_step`
        starts afresh. Raises CanLinkError."""
        self.reset_startup()
        self.send_batch(self.make_stop(), now_ns)

    def estop(self, now_ns: int) -> None:
        """Emergency stop both drives; a later :meth:`startup_step` starts afresh.
        Raises CanLinkError."""
        self.reset_startup()
        self.send_batch(self.make_estop(), now_ns)

    def clear_errors(self, now_ns: int) -> None:
        """Ask both drives to clear their errors. Raises CanLinkError."""
        self.send_batch(self.make_clear_errors(), now_ns)

    @abstractmethod
    def startup_step(self, now_ns: int) -> StartupStatus:
        """Advance the non-blocking start sequence; call every tick until done.

        Raises:
            CanLinkError: a start frame could not be sent.
        """

    @abstractmethod
    def reset_startup(self) -> None:
        """Forget any start-up progress: the next :meth:`startup_step` starts over
        (after a fault reset, a stop or an emergency stop)."""

    @abstractmethod
    def poll(self, now_ns: int) -> None:
        """Drain the received frames and update the feedback; never raises."""

    def _drain(self, bus: can.BusABC, log: Callable[[can.Message], None] | None,
               max_frames: int, handle: Callable[[can.Message, int], None],
               now_ns: int) -> None:
        """The receive loop every protocol's :meth:`poll` runs: at most ``max_frames``
        frames from ``bus``, each stamped with ``now_ns`` and logged (when ``log``), then
        ``handle(msg, now_ns)``; a failing ``recv`` (undecodable datagram, closed bus) is
        counted in ``rx_recv_errors``, kept in ``last_rx_error`` and ends the drain."""
        recv = bus.recv
        for _ in range(max_frames):
            try:
                msg = recv(0.0)
            except Exception as err:  # noqa: BLE001 - any backend failure is counted
                self.counters.rx_recv_errors += 1
                self.last_rx_error = f"{type(err).__name__}: {err}"
                return
            if msg is None:
                return
            if log is not None:
                msg.timestamp = now_ns * 1e-9
                log(msg)
            handle(msg, now_ns)

    @abstractmethod
    def feedback(self, side: DriveSide) -> DriveFeedback:
        """The live feedback record of one drive (updated in place by poll)."""

    @abstractmethod
    def bus_state(self) -> can.BusState:
        """ACTIVE, ERROR_PASSIVE or BUS_OFF, as far as the link can tell."""

    @abstractmethod
    def cyclic_frame_ids(self, side: DriveSide) -> tuple[int, int]:
        """(heartbeat id, speed-feedback id): the arbitration ids (11-bit) of the
        frames one drive sends cyclically, for the bench's timing checks."""

    def rebase_time(self, offset_ns: int) -> None:
        """Move the time origin: every time this protocol keeps (feedback times,
        and in implementations start-up times) becomes ``t - offset_ns``.

        For a caller whose clock restarts, e.g. the bench, which brings the drives
        up at negative run time and then starts the scenario at 0. Implementations
        that keep more times extend this (and call it).
        """
        for side in DriveSide:
            fb = self.feedback(side)
            if fb.heartbeat_t_ns is not None:
                fb.heartbeat_t_ns -= offset_ns
            if fb.feedback_t_ns is not None:
                fb.feedback_t_ns -= offset_ns


__all__ = ["DriveFeedback", "DriveProtocol", "DriveSide", "LinkCounters", "StartupPhase",
           "StartupStatus"]
