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

from firmware_bridge.can.busload import CyclicFrame
from firmware_bridge.can.cia402.od import check_vehicle
from firmware_bridge.can.cia402.protocol import Cia402Counters, Cia402Drives, FrameLog
from firmware_bridge.config import Cia402DriveConfig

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


#: CiA 301 predefined connection set: function code base of each COB-ID a node uses
_NODE_COB_BASES = {0x080: "EMCY", 0x180: "TPDO1", 0x200: "RPDO1", 0x280: "TPDO2",
                   0x300: "RPDO2", 0x380: "TPDO3", 0x400: "RPDO3", 0x480: "TPDO4",
                   0x500: "RPDO4", 0x580: "SDO tx", 0x600: "SDO rx", 0x700: "heartbeat"}
_NMT_ID, _SYNC_ID = 0x000, 0x080


def frame_ids(vehicle: VehicleConfig) -> dict[int, str]:
    """Every COB-ID the two drives (and the NMT/SYNC master) may use, with what uses it."""
    out = {_NMT_ID: "NMT", _SYNC_ID: "SYNC"}
    for side in ("left", "right"):
        nid = getattr(vehicle.drive.node_ids, side)
        for base, what in _NODE_COB_BASES.items():
            out[base + nid] = f"drive.node_ids.{side} (CANopen node {nid} {what})"
    return out


def cyclic_traffic(vehicle: VehicleConfig) -> list[CyclicFrame]:
    """Two drives' cyclic frames with every PDO at its worst case (DLC 8; the EDS's
    exact mapping lengths are checked, lower, by ``check_vehicle``)."""
    d = vehicle.drive
    assert isinstance(d, Cia402DriveConfig)
    fb_hz = 1.0 / d.feedback_period_s
    out = [CyclicFrame("RPDO1", 2 * vehicle.motion.rate_hz, 8),
           CyclicFrame("TPDO1", 2 * fb_hz, 8),
           CyclicFrame("heartbeat", 2 / d.heartbeat_period_s, 1)]
    if d.pdo.tpdo2:
        out.append(CyclicFrame("TPDO2", 2 * fb_hz, 8))
    if d.mode_of_operation == "cyclic_sync_velocity" and d.sync_period_s:
        out.append(CyclicFrame("SYNC", 1.0 / d.sync_period_s, 0))
    return out


__all__ = ["Cia402Counters", "Cia402Drives", "check_vehicle", "cyclic_traffic", "frame_ids",
           "make"]
