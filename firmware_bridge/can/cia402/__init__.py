"""CiA 402 drives over CANopen with the ``canopen`` library (``drive.protocol: cia402``).

:class:`~firmware_bridge.can.cia402.protocol.Cia402Drives` is the protocol;
``generic_velocity_drive.eds`` the shipped EDS. See docs/cia402.md.
"""

from firmware_bridge.can.cia402.protocol import Cia402Counters, Cia402Drives

__all__ = ["Cia402Counters", "Cia402Drives"]
