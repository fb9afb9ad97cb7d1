"""The drive protocol seam: one small interface, one class per real protocol.

The controller talks to its two wheel drives only through :class:`DriveProtocol`
(first implementation: :class:`firmware_bridge.can.odrive.OdriveCanSimple`).
Time is always an argument (``now_ns``, integer nanoseconds since the run
started); no implementation reads a clock, so simulated time works.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from enum import StrEnum

import can

from firmware_bridge.faults import FaultCause


class DriveSide(StrEnum):
    """Which wheel a drive turns."""

    LEFT = "left"
    RIGHT = "right"


@dataclass(slots=True)
class DriveFeedback:
    """What is known about one drive, updated by :meth:`DriveProtocol.poll`.

    Times are the ``now_ns`` of the poll that received the frame (not the frame's
    own timestamp); ``None`` until the first such frame.
    """

    node_id: int
    axis_state: int = 0
    axis_error: int = 0
    heartbeat_t_ns: int | None = None
    encoder_t_ns: int | None = None
    wheel_radps: float = 0.0  # measured wheel speed, wheel frame, sign applied
    # Protocol-neutral fields (the seam's target shape; CiA 402 fills these)
    running: bool = False     # in velocity control (CiA 402 "Operation enabled")
    faulted: bool = False     # the drive reports a fault (CiA 402 Fault, an EMCY)
    error_code: int = 0       # the protocol's own code (CiA 402: the EMCY error code)
    error_name: str = ""      # its name ("" when none)
    feedback_t_ns: int | None = None  # now_ns of the poll that got the last speed feedback


@dataclass(slots=True)
class LinkCounters:
    """Frame counters of one protocol instance (monotonic, never reset).

    Every received frame is counted once in ``rx_frames`` and exactly once in one
    class: ``rx_frames == rx_heartbeat + rx_encoder + rx_unknown + rx_bad_length
    + rx_bad_value + rx_error_frames + rx_remote + rx_echo``.
    """

    tx_frames: int = 0       # frames handed to the bus successfully
    tx_errors: int = 0       # frames whose send raised can.CanError
    rx_frames: int = 0       # every frame received
    rx_heartbeat: int = 0    # accepted heartbeats of our drives
    rx_encoder: int = 0      # accepted encoder estimates of our drives
    rx_unknown: int = 0      # foreign node, unknown command, extended id, CAN FD
    rx_bad_length: int = 0   # known command with the wrong DLC
    rx_bad_value: int = 0    # right length but a non-finite float (garbage)
    rx_error_frames: int = 0  # CAN error frames
    rx_remote: int = 0       # remote (RTR) frames not sent by us
    rx_echo: int = 0         # host-to-drive frames (our own, echoed back)
    rx_recv_errors: int = 0  # bus.recv() raised (undecodable datagram, closed bus)

    def as_dict(self) -> dict[str, int]:
        """All counters by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def rx_classified(self) -> int:
        """Sum of the per-class rx counters (equals ``rx_frames``)."""
        return (self.rx_heartbeat + self.rx_encoder + self.rx_unknown + self.rx_bad_length
                + self.rx_bad_value + self.rx_error_frames + self.rx_remote + self.rx_echo)


class StartupPhase(StrEnum):
    IN_PROGRESS = "in_progress"
    READY = "ready"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class StartupStatus:
    """Result of one :meth:`DriveProtocol.startup_step`.

    ``message`` is empty while in progress and when ready; when failed it names
    every drive that did not come up, e.g.
    ``"drive right (node 1): no heartbeat within 2.0 s"``.
    """

    phase: StartupPhase
    message: str = ""
    cause: FaultCause | None = None  # DRIVE_STARTUP_FAILED when failed (subject: the side)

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

    Send failures raise :class:`~firmware_bridge.errors.CanLinkError` (the
    controller turns them into a latched fault); received garbage never raises,
    it is counted in :attr:`counters`.
    """

    counters: LinkCounters

    @abstractmethod
    def startup_step(self, now_ns: int) -> StartupStatus:
        """Advance the non-blocking start sequence; call every tick until done.

        Raises:
            CanLinkError: a start frame could not be sent.
        """

    @abstractmethod
    def command(self, left_wheel_radps: float, right_wheel_radps: float, now_ns: int) -> None:
        """Send one tick's wheel velocity setpoints (rad/s at the wheel) as one batch.

        Raises:
            CanLinkError: a frame could not be sent.
            ValueError: a setpoint is not finite or not representable.
        """

    @abstractmethod
    def poll(self, now_ns: int) -> None:
        """Drain the received frames and update the feedback; never raises."""

    @abstractmethod
    def feedback(self, side: DriveSide) -> DriveFeedback:
        """The live feedback record of one drive (updated in place by poll)."""

    @abstractmethod
    def clear_errors(self, now_ns: int) -> None:
        """Ask both drives to clear their errors. Raises CanLinkError."""

    @abstractmethod
    def stop(self, now_ns: int) -> None:
        """Zero velocity, then idle, on both drives. Raises CanLinkError."""

    @abstractmethod
    def estop(self, now_ns: int) -> None:
        """Emergency stop both drives. Raises CanLinkError."""

    @abstractmethod
    def reset_startup(self) -> None:
        """Forget any start-up progress: the next :meth:`startup_step` starts over."""

    @abstractmethod
    def bus_state(self) -> can.BusState:
        """ACTIVE, ERROR_PASSIVE or BUS_OFF, as far as the link can tell."""


__all__ = ["DriveFeedback", "DriveProtocol", "DriveSide", "LinkCounters", "StartupPhase",
           "StartupStatus"]
