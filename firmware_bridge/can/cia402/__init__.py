"""CiA 402 drives over CANopen with the ``canopen`` library (``drive.protocol: cia402``).

:class:`~firmware_bridge.can.cia402.protocol.Cia402Drives` is the protocol;
``generic_velocity_drive.eds`` the shipped EDS. See docs/cia402.md.

Only ``firmware_bridge/can/`` and the bench's CiA 402 simulator import this
package (a test enforces it); everything else goes through
:func:`firmware_bridge.can.make_drive_protocol` (which calls :func:`make`) and
:func:`firmware_bridge.can.check_drive_config` (:func:`check_vehicle`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from firmware_bridge.can.cia402.od import check_vehicle
from firmware_bridge.can.cia402.protocol import Cia402Counters, Cia402Drives, FrameLog

if TYPE_CHECKING:
    import can

    from firmware_bridge.config import VehicleConfig


def make(vehicle: VehicleConfig, bus: can.BusABC, *, log: FrameLog | None = None
         ) -> Cia402Drives:
    """The two CiA 402 drives of a vehicle file (``drive.protocol: cia402``) on ``bus``.

    Raises:
        ConfigError: the EDS or the mapping does not fit (as at load).
    """
    return Cia402Drives(bus, vehicle, log=log)


__all__ = ["Cia402Counters", "Cia402Drives", "check_vehicle", "make"]
