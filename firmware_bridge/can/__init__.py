"""The CAN motor link: codecs (bytes ⇄ frozen dataclasses), bus, drive protocols.

:func:`make_drive_protocol` chooses the protocol by ``vehicle.drive.protocol``
(each protocol module is imported only when chosen); :func:`check_drive_config`
runs a protocol's own load-time checks (a CiA 402 EDS and its mapping).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import can

    from firmware_bridge.can.protocol import DriveProtocol
    from firmware_bridge.config import VehicleConfig


def make_drive_protocol(vehicle: VehicleConfig, bus: can.BusABC | Any, *,
                        log: Callable[[can.Message], None] | None = None) -> DriveProtocol:
    """The drive protocol of ``vehicle.drive.protocol`` on ``bus``.

    Raises:
        ConfigError: the protocol's files do not fit (CiA 402: EDS, mapping).
    """
    if vehicle.drive.protocol == "cia402":
        from firmware_bridge.can.cia402 import Cia402Drives
        return Cia402Drives(bus, vehicle, log=log)
    from firmware_bridge.can.odrive import OdriveCanSimple
    return OdriveCanSimple(bus, vehicle.drive, vehicle.geometry, log=log)  # type: ignore[arg-type]


def check_drive_config(vehicle: VehicleConfig, vehicle_path: Path) -> VehicleConfig:
    """A protocol's load-time checks; returns the vehicle with its paths resolved.

    Raises:
        ConfigError: naming the vehicle file, the key and why.
    """
    if vehicle.drive.protocol == "cia402":
        from firmware_bridge.can.cia402.od import check_vehicle
        return check_vehicle(vehicle, vehicle_path)
    return vehicle


__all__ = ["check_drive_config", "make_drive_protocol"]
