"""The drives' frames as the bench reads them off the bus, one decoder per drive protocol.

Process mode sees the controller and its drives only through CAN frames
(:mod:`hil.dut.bus_observer`). What it needs of the drives' frames is the same for
every protocol: the controller's velocity command to each drive and the drive's
measured velocity, both as wheel rad/s, plus the per-drive traffic the bench's
own checks read (:class:`DriveTraffic`). :class:`DriveFrames` is that seam; each
protocol's decoder reuses its own package's codec (never restates a bit layout)
and is chosen by ``vehicle.drive.protocol`` from :data:`DECODERS`
(``name -> "module:Class"``, imported only when chosen).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import can

from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError

#: drive protocol (``drive.protocol``) -> its decoder, ``"module:Class"``
DECODERS = {
    "odrive_can_simple": "hil.dut.drive_frames.odrive:OdriveFrames",
    "cia402": "hil.dut.drive_frames.cia402:Cia402Frames",
}
#: the drive protocols whose frames the bench reads (process mode's eyes)
OBSERVED_PROTOCOLS = tuple(DECODERS)
#: index of each side in the decoders' (left, right) pairs
LEFT, RIGHT = 0, 1


#: a velocity command (``DriveTraffic.commands``): its value in the protocol's unit
VEL = "vel"
#: a state command: asks the drive to run (ODrive closed-loop control, CiA 402 enable
#: operation), to stop (ODrive IDLE, CiA 402 quick stop or disable voltage), or else
RUN, STOP, OTHER = "run", "stop", "other"
#: a state report (``DriveTraffic.reports``): running (ODrive closed-loop control, CiA 402
#: Operation enabled), stopped (ODrive IDLE, CiA 402 a disabled state or a finished quick
#: stop), or else (``OTHER``)
RUNNING, STOPPED = "running", "stopped"


@dataclass(frozen=True)
class TrafficWords:
    """How a protocol names what :class:`DriveTraffic` holds (the checks' messages), and
    whether a master keeps sending zero velocity after its stop command (CiA 402 keeps
    each drive's RPDO alive: its deadline is watched in every power state)."""

    vel: str          # "Set_Input_Vel"
    unit: str         # "turns/s"
    run: str          # "closed-loop control"
    stop: str         # "IDLE"
    report: str       # "heartbeat"
    keep_alive: bool = False


@dataclass
class DriveTraffic:
    """What went over the bus to and from one drive, run times in s.

    ``heartbeats``: t of each of the drive's alive frames (ODrive Heartbeat, CiA 402 NMT
    heartbeat); ``reports``: (t, :data:`RUNNING` | :data:`STOPPED` | :data:`OTHER`) of each
    state the drive reported (ODrive Heartbeat's axis state, CiA 402 TPDO1 statusword);
    ``encoders``: t of each velocity feedback; ``commands``: (t, kind, value) of each
    command the host sent the drive: (:data:`VEL`, the velocity in ``words.unit``) or
    (:data:`RUN` | :data:`STOP` | :data:`OTHER`, the protocol's code: ODrive requested axis
    state, CiA 402 controlword, listed when it changes).
    """

    node_id: int
    words: TrafficWords
    heartbeats: list[float] = field(default_factory=list)
    reports: list[tuple[float, str]] = field(default_factory=list)
    encoders: list[float] = field(default_factory=list)
    commands: list[tuple[float, str, float]] = field(default_factory=list)


def plain_frame(msg: can.Message) -> bool:
    """A data frame with an 11-bit id (what every drive protocol here uses)."""
    return not (msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame)


class DriveFrames(ABC):
    """One vehicle's drive frames: which ids carry what, and their values in wheel rad/s.

    Built once per observation (``Decoder(vehicle)``); a subclass fills
    :attr:`command_ids` (the controller's velocity command to a drive) and
    :attr:`measured_ids` (the drive's velocity feedback), id -> side (:data:`LEFT`,
    :data:`RIGHT`), and decodes their payloads. A payload that does not decode (a
    wrong length) gives None, never an exception.
    """

    protocol: ClassVar[str]
    #: :meth:`traffic` reads this protocol's start-up and stop (``hil bench --dut process``)
    reads_traffic: ClassVar[bool] = False

    def __init__(self, vehicle: VehicleConfig) -> None:
        d = vehicle.drive
        self.vehicle = vehicle
        self.node_ids = (d.node_ids.left, d.node_ids.right)
        self.command_ids: dict[int, int] = {}
        self.measured_ids: dict[int, int] = {}

    @abstractmethod
    def command_radps(self, side: int, data: bytes | bytearray) -> float | None:
        """The wheel speed (rad/s, wheel sign applied) a velocity command frame to
        ``side``'s drive asks for, or None (not a valid command payload)."""

    @abstractmethod
    def measured_radps(self, side: int, data: bytes | bytearray) -> float | None:
        """The wheel speed (rad/s) a feedback frame of ``side``'s drive reports, or None."""

    def command_error(self) -> tuple[float, float, float]:
        """How far an observed command may be from the controller's own, as (v m/s,
        ω rad/s, wheel rad/s): 0 for float commands (the default); a protocol of
        integer units overrides it (half a unit at each wheel)."""
        return 0.0, 0.0, 0.0

    def stop_frames(self) -> list[can.Message] | None:
        """Frames that stop both drives when sent by a bench that never started them
        (the program's own stop was not seen), or None: the protocol's own stop does
        (:meth:`~firmware_bridge.can.protocol.DriveProtocol.stop`)."""
        return None

    def traffic(self, frames: Sequence[can.Message], t0: float) -> dict[str, DriveTraffic]:
        """Per side (``left``, ``right``): the drive's traffic among ``frames`` (receive
        timestamps; ``t0`` is run time 0), for the bench's per-drive checks.

        Raises:
            ConfigError: this protocol's traffic is not read by the bench (one line).
        """
        raise ConfigError("bus observer", "", str(traffic_unsupported(self.vehicle)))


def unsupported(vehicle: VehicleConfig) -> str | None:
    """Why the bench cannot read ``vehicle``'s drive frames (one line naming the protocol
    and the mode), or None."""
    proto = vehicle.drive.protocol
    if proto in DECODERS:
        return None
    return (f"vehicle {vehicle.name}: drive.protocol {proto}: --dut process reads the "
            f"drives' frames as {', '.join(OBSERVED_PROTOCOLS)} only (its bus observer)")


def _load(target: str) -> type[DriveFrames]:
    module, cls = target.split(":")
    decoder: type[DriveFrames] = getattr(importlib.import_module(module), cls)
    return decoder


def _decoder(vehicle: VehicleConfig) -> type[DriveFrames]:
    why = unsupported(vehicle)
    if why is not None:
        raise ConfigError("bus observer", "", why)
    return _load(DECODERS[vehicle.drive.protocol])


def traffic_unsupported(vehicle: VehicleConfig) -> str | None:
    """Why the bench's per-drive start-up and stop checks (``hil bench --dut process``)
    cannot read ``vehicle``'s drives (one line), or None."""
    why = unsupported(vehicle)
    if why is not None or _decoder(vehicle).reads_traffic:
        return why
    readers = ", ".join(p for p, target in DECODERS.items() if _load(target).reads_traffic)
    return (f"vehicle {vehicle.name}: drive.protocol {vehicle.drive.protocol}: the bench's "
            f"per-drive start-up and stop checks (--dut process with external drives) read "
            f"{readers} only")


def drive_frames(vehicle: VehicleConfig) -> DriveFrames:
    """The decoder of ``vehicle``'s drive protocol.

    Raises:
        ConfigError: no decoder reads that protocol (:func:`unsupported`).
    """
    return _decoder(vehicle)(vehicle)


__all__ = ["DECODERS", "LEFT", "OBSERVED_PROTOCOLS", "OTHER", "RIGHT", "RUN", "RUNNING", "STOP",
           "STOPPED", "VEL", "DriveFrames", "DriveTraffic", "TrafficWords", "drive_frames",
           "plain_frame", "traffic_unsupported", "unsupported"]
