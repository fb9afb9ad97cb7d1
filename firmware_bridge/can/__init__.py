"""The CAN motor link: bus, frames, logs, and the drive protocols behind one seam.

:func:`make_drive_protocol` is the one place a protocol is chosen (by
``vehicle.drive.protocol``); it imports the protocol's package only when it is
chosen, as python-can's interface registry does. Nothing outside
``firmware_bridge/can/`` imports a protocol package (a test enforces it).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import can

    from firmware_bridge.can.protocol import DriveProtocol
    from firmware_bridge.config import VehicleConfig

#: ``drive.protocol`` -> the module whose ``make(vehicle, bus, *, log)`` builds it
PROTOCOLS: dict[str, str] = {
    "odrive_can_simple": "firmware_bridge.can.odrive",
}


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
    """
    name = vehicle.drive.protocol
    module = PROTOCOLS.get(name)
    if module is None:
        raise ValueError(f"drive.protocol {name!r}: expected one of {', '.join(PROTOCOLS)}")
    make: Callable[..., DriveProtocol] = importlib.import_module(module).make
    return make(vehicle, bus, log=log)


__all__ = ["PROTOCOLS", "make_drive_protocol"]
