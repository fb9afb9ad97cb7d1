"""One typed fault cause for the whole controller (docs/design.md, the safety chain and the program).

Every stage of the safety chain that can latch a fault (sensor health, the link
watchdog, the drive start-up, CAN sends, an emergency stop) returns a
:class:`FaultCause`: a :class:`FaultKind`, the subject it concerns (a sensor
channel, ``left``/``right`` drive, ``bus``), and where it applies the measured
value and the bound it broke. Causes are compared by kind, never by text.

The integer values of :class:`FaultKind` are the value table of the
controller's status frame in the repository's DBC
(``firmware_bridge/can/qolo_controller.dbc``): they are a wire format, so a
value is never reused or renumbered, only added.

``str(cause)`` is the one-line human text used in logs and reports, e.g.
``sensor stuck: fsr3, value 812 mV (bound 0.5 mV), for 2.00 s``; ``as_dict()``
keeps the kind's name (``sensor_stuck``) and its code for machines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class FaultKind(IntEnum):
    """Why the controller latched a fault. Values are on the wire: never renumber."""

    NONE = 0
    # Sensor health (the ADC and its channels)
    SENSOR_NO_SAMPLE = 1       # the ADC delivered no sample at all
    SENSOR_STALE = 2           # the newest sample is older than the limit
    SENSOR_TIMING = 3          # a sample from the future, or time went backwards
    SENSOR_CHANNEL_COUNT = 4   # a sample with the wrong number of channels
    SENSOR_NAN = 5
    SENSOR_INFINITE = 6
    SENSOR_OUT_OF_RANGE = 7
    SENSOR_SATURATED = 8
    SENSOR_STUCK = 9
    # The CAN link
    CAN_BUS_OFF = 20
    CAN_ERROR_PASSIVE = 21
    CAN_SEND_FAILED = 22
    CAN_FOREIGN_COMMAND = 23   # a frame on one of our command ids that we did not send
    CAN_SECOND_CONTROLLER = 24  # another controller's status frame on our bus
    # The drives
    DRIVE_HEARTBEAT_MISSING = 30
    DRIVE_FEEDBACK_MISSING = 31
    DRIVE_ERROR = 32           # the drive reports an error (ODrive axis error, CiA 402 fault)
    DRIVE_NOT_RUNNING = 33     # the drive left closed-loop control / operation enabled
    DRIVE_EMERGENCY = 34       # a CANopen EMCY message
    DRIVE_STARTUP_FAILED = 35  # a drive did not come up (or its configuration failed)
    DRIVE_SDO_ABORT = 36       # a drive aborted an SDO transfer (value: the abort code)
    DRIVE_MODE_MISMATCH = 37   # 6061h is not the mode of operation set (value: 6061h)
    DRIVE_IDENTITY_MISMATCH = 38  # 1018h is not the vehicle file's (value: read, bound: expected)
    # Requested
    ESTOP_REQUESTED = 40
    STOP_REQUESTED = 41        # a controlled stop asked for from outside (SIGTERM/SIGINT to
                               # qolo-controller, an interrupted bench)
    # The controller itself
    CONTROLLER_STALLED = 50    # the motion loop did not run for longer than motion.stall_s
                               # (the process was stopped or starved): its state is stale

    @property
    def family(self) -> str:
        """``sensor``, ``can``, ``drive``, ``estop``, ``controller`` or ``none``."""
        v = int(self)
        if v == 0:
            return "none"
        if v < 20:
            return "sensor"
        if v < 30:
            return "can"
        if v < 40:
            return "drive"
        if v < 50:
            return "estop"
        return "controller"


@dataclass(frozen=True, slots=True)
class FaultCause:
    """A typed fault cause.

    Attributes:
        kind: what failed.
        subject: which sensor channel (its name), drive (``left``/``right``,
            with its node in ``detail``) or ``bus``; empty if none applies.
        value: the measured value where one applies (units in ``unit``), else None.
        bound: the bound it broke, same units, else None.
        unit: the unit of ``value`` and ``bound`` (``mV``, ``s``, ``count``), or ``""``.
        detail: extra text for people (an error name, a node id); never compared.
    """

    kind: FaultKind
    subject: str = ""
    value: float | None = None
    bound: float | None = None
    unit: str = ""
    detail: str = ""

    def __str__(self) -> str:
        parts = [self.kind.name.lower().replace("_", " ")]
        if self.subject:
            parts.append(self.subject)
        if self.value is not None:
            v = f"{self.value:g}" if math.isfinite(self.value) else str(self.value)
            text = f"value {v}{(' ' + self.unit) if self.unit else ''}"
            if self.bound is not None:
                text += f" (bound {self.bound:g}{(' ' + self.unit) if self.unit else ''})"
            parts.append(text)
        if self.detail:
            parts.append(self.detail)
        return ": ".join(parts[:2]) + ("" if len(parts) <= 2 else ", " + ", ".join(parts[2:]))

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (report.json, trace events): kind by name and code."""
        return {"kind": self.kind.name.lower(), "code": int(self.kind), "subject": self.subject,
                "value": self.value, "bound": self.bound, "unit": self.unit,
                "detail": self.detail, "text": str(self)}

    @property
    def family(self) -> str:
        """The kind's family (``sensor``, ``can``, ``drive``, ``estop``)."""
        return self.kind.family


__all__ = ["FaultCause", "FaultKind"]
