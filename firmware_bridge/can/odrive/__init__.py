"""ODrive "CAN Simple" (``drive.protocol: odrive_can_simple``).

- :mod:`~firmware_bridge.can.odrive.codec`: frame layouts, ids, enums (no I/O);
- :mod:`~firmware_bridge.can.odrive.link`: :class:`OdriveCanSimple`, the
  :class:`~firmware_bridge.can.protocol.DriveProtocol` of two ODrives;
- :mod:`~firmware_bridge.can.odrive.startup`: its non-blocking start sequence;
- :mod:`~firmware_bridge.can.odrive.dbc`: the repository's DBC (cantools).

Only ``firmware_bridge/can/`` and the bench's ODrive simulator import this
package (a test enforces it); everything else goes through
:func:`firmware_bridge.can.make_drive_protocol`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from firmware_bridge.can.busload import CyclicFrame
from firmware_bridge.can.odrive.codec import CMD_MASK, NODE_SHIFT
from firmware_bridge.can.odrive.link import FrameLog, OdriveCanSimple
from firmware_bridge.config import DriveConfig

if TYPE_CHECKING:
    import can

    from firmware_bridge.config import VehicleConfig


def make(vehicle: VehicleConfig, bus: can.BusABC, *, log: FrameLog | None = None
         ) -> OdriveCanSimple:
    """The ODrive link of a vehicle file's ``drive`` and ``geometry`` on ``bus``.

    Raises:
        TypeError: the vehicle's drive is not ``odrive_can_simple`` (the factory
            chooses by ``drive.protocol``, so only a direct call can get here).
    """
    if not isinstance(vehicle.drive, DriveConfig):
        raise TypeError("the ODrive link needs drive.protocol: odrive_can_simple")
    return OdriveCanSimple(bus, vehicle.drive, vehicle.geometry, log=log)


def frame_ids(vehicle: VehicleConfig) -> dict[int, str]:
    """Every arbitration id the two drives may use (``node_id << 5 | cmd`` for every
    cmd), with what uses it."""
    out: dict[int, str] = {}
    for side in ("left", "right"):
        nid = getattr(vehicle.drive.node_ids, side)
        for cmd in range(CMD_MASK + 1):
            out[nid << NODE_SHIFT | cmd] = f"drive.node_ids.{side} (ODrive node {nid})"
    return out


def cyclic_traffic(vehicle: VehicleConfig) -> list[CyclicFrame]:
    """Two drives' cyclic frames (all DLC 8): Set_Input_Vel at the motion rate,
    encoder estimates every ``encoder_period_s``, heartbeats every ``heartbeat_period_s``."""
    d = vehicle.drive
    assert isinstance(d, DriveConfig)
    drives = 2
    return [CyclicFrame("Set_Input_Vel", drives * vehicle.motion.rate_hz, 8),
            CyclicFrame("Get_Encoder_Estimates", drives / d.encoder_period_s, 8),
            CyclicFrame("Heartbeat", drives / d.heartbeat_period_s, 8)]


__all__ = ["OdriveCanSimple", "cyclic_traffic", "frame_ids", "make"]
