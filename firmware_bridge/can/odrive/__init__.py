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


__all__ = ["OdriveCanSimple", "make"]
