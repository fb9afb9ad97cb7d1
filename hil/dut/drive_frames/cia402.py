"""CiA 402 frames as the bench reads them (``drive.protocol: cia402``).

Commands: each drive's RPDO1 (controlword + target velocity 60FFh); feedback: its
TPDO1 (statusword + velocity actual value 606Ch). The payload layouts are the
vehicle's PDO mapping compiled from the EDS by
:func:`firmware_bridge.can.cia402.od.drive_model` (the codecs the controller packs
and unpacks with), the COB-IDs those of :mod:`firmware_bridge.can.cia402.frames`, the
velocity unit :func:`~firmware_bridge.can.cia402.od.velocity_per_wheel_radps`.
Wheel rad/s = drive units / (units per wheel rad/s, wheel sign applied).
"""

from __future__ import annotations

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.can.cia402.od import PdoLayout, drive_model, velocity_per_wheel_radps
from firmware_bridge.config import VehicleConfig
from firmware_bridge.kinematics import body_speeds
from hil.dut.drive_frames import DriveFrames

#: the mapped objects read here (CiA 402-2: index, sub-index)
TARGET_VELOCITY = (0x60FF, 0)
VELOCITY_ACTUAL = (0x606C, 0)


class _Field:
    """One mapped object of a PDO: its codec, its payload length and its place."""

    __slots__ = ("at", "codec", "length")

    def __init__(self, layout: PdoLayout, entry: tuple[int, int]) -> None:
        self.codec, self.length = layout.codec, layout.length
        self.at = layout.entries.index(entry)   # the mapping is checked at load

    def value(self, data: bytes | bytearray) -> int | None:
        if len(data) != self.length:
            return None
        return int(self.codec.unpack_from(data)[self.at])


class Cia402Frames(DriveFrames):
    """RPDO1 target velocities and TPDO1 velocity actual values of two CiA 402 drives."""

    protocol = "cia402"

    def __init__(self, vehicle: VehicleConfig) -> None:
        super().__init__(vehicle)
        d = vehicle.drive
        assert isinstance(d, Cia402DriveConfig)  # chosen by drive.protocol
        model = drive_model(vehicle)
        ks = velocity_per_wheel_radps(d, vehicle.geometry.gear_ratio)
        self._k = (ks["left"], ks["right"])
        self._target = _Field(model.rpdo1, TARGET_VELOCITY)
        self._actual = _Field(model.tpdo1, VELOCITY_ACTUAL)
        self.command_ids = {f.COB_RPDO1 + n: i for i, n in enumerate(self.node_ids)}
        self.measured_ids = {f.COB_TPDO1 + n: i for i, n in enumerate(self.node_ids)}

    def command_radps(self, side: int, data: bytes | bytearray) -> float | None:
        units = self._target.value(data)
        return None if units is None else units / self._k[side]

    def command_error(self) -> tuple[float, float, float]:
        """Half a drive unit at each wheel (the controller rounds its setpoint to the
        unit), and the v (m/s) and ω (rad/s) it can shift."""
        half_l, half_r = 0.5 / abs(self._k[0]), 0.5 / abs(self._k[1])
        v_err, _ = body_speeds(half_l, half_r, self.vehicle.geometry)
        _, w_err = body_speeds(-half_l, half_r, self.vehicle.geometry)
        return v_err, abs(w_err), max(half_l, half_r)

    def measured_radps(self, side: int, data: bytes | bytearray) -> float | None:
        units = self._actual.value(data)
        return None if units is None else units / self._k[side]


__all__ = ["TARGET_VELOCITY", "VELOCITY_ACTUAL", "Cia402Frames"]
