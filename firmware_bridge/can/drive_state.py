"""What the drive protocol seam reports, in protocol-neutral terms: which wheel
(:class:`DriveSide`), each drive's feedback (:class:`DriveFeedback`), the link's
frame counters (:class:`LinkCounters`) and a start-up step's result
(:class:`StartupStatus`). Plain records: no I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import StrEnum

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
    + rx_bad_length + rx_bad_value + rx_error_frames + rx_remote + rx_echo + rx_foreign``.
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
    rx_echo: int = 0         # frames only this host sends (commands, status), handed back
    rx_foreign: int = 0      # host-to-drive frames on our ids that we did not send
    rx_recv_errors: int = 0  # bus.recv() raised (undecodable datagram, closed bus)

    def as_dict(self) -> dict[str, int]:
        """All counters by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def rx_classified(self) -> int:
        """Sum of the per-class rx counters (equals ``rx_frames``)."""
        return (self.rx_heartbeat + self.rx_feedback + self.rx_emergency + self.rx_unknown
                + self.rx_bad_length + self.rx_bad_value + self.rx_error_frames
                + self.rx_remote + self.rx_echo + self.rx_foreign)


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


__all__ = ["DriveFeedback", "DriveSide", "LinkCounters", "StartupPhase", "StartupStatus"]
