"""The CAN motor link: bus, frames, logs, and the drive protocols behind one seam.

:func:`make_drive_protocol` is the one place a protocol is chosen (by
``vehicle.drive.protocol``); it imports the protocol's package only when it is
chosen, as python-can's interface registry does. :func:`check_drive_config` runs
a protocol's own load-time checks (a CiA 402 EDS and its mapping), when the
protocol has any. Nothing outside ``firmware_bridge/can/`` imports a protocol
package (a test enforces it).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import can

    from firmware_bridge.can.protocol import DriveProtocol
    from firmware_bridge.config import VehicleConfig

#: ``drive.protocol`` -> the module whose ``make(vehicle, bus, *, log)`` builds it
#: (and whose optional ``check_vehicle(vehicle, vehicle_path)`` checks its files)
PROTOCOLS: dict[str, str] = {
    "odrive_can_simple": "firmware_bridge.can.odrive",
    "cia402": "firmware_bridge.can.cia402",
}


def protocol_module(vehicle: VehicleConfig) -> ModuleType:
    """The package of the vehicle's ``drive.protocol``, imported now. Each has
    ``make``, ``frame_ids(vehicle)`` (every id its drives may use, for the
    controller's own frames to avoid) and ``cyclic_traffic(vehicle)`` (the drives'
    cyclic frames, for the bus-load budget).

    Raises:
        ValueError: a protocol this build does not have.
    """
    name = vehicle.drive.protocol
    module = PROTOCOLS.get(name)
    if module is None:
        raise ValueError(f"drive.protocol {name!r}: expected one of {', '.join(PROTOCOLS)}")
    return importlib.import_module(module)


_protocol_module = protocol_module


def make_drive_protocol(vehicle: VehicleConfig, bus: can.BusABC, *,
                        log: Callable[[can.Message], None] | None = None) -> DriveProtocol:
    """The drive protocol of a vehicle file on an open python-can bus.

    Args:
        vehicle: the validated vehicle file (``drive.protocol`` picks the class).
        bus: the open bus (see :func:`firmware_bridge.can.bus.open_bus`).
        log: called with every frame sent and received (e.g. a ``CanLog``).

    Raises:
        ValueError: a protocol this build does not have (the vehicle file's
            validation refuses unknown names first).
        ConfigError: the protocol's files do not fit (CiA 402: EDS, mapping).
    """
    make: Callable[..., DriveProtocol] = _protocol_module(vehicle).make
    return make(vehicle, bus, log=log)


def check_drive_config(vehicle: VehicleConfig, vehicle_path: Path) -> VehicleConfig:
    """A protocol's load-time checks; returns the vehicle with its paths resolved
    (unchanged for a protocol without checks).

    Raises:
        ConfigError: naming the vehicle file, the key and why.
    """
    check: Callable[[VehicleConfig, Path], VehicleConfig] | None = getattr(
        _protocol_module(vehicle), "check_vehicle", None)
    return vehicle if check is None else check(vehicle, vehicle_path)


__all__ = ["PROTOCOLS", "check_drive_config", "make_drive_protocol", "protocol_module"]
