"""CiA 402 frames as the bench reads them (``drive.protocol: cia402``).

Commands: each drive's RPDO1 (controlword + target velocity 60FFh); feedback: its
TPDO1 (statusword + velocity actual value 606Ch). The payload layouts are the
vehicle's PDO mapping compiled from the EDS by
:func:`firmware_bridge.can.cia402.od.drive_model` (the codecs the controller packs
and unpacks with), the COB-IDs those of :mod:`firmware_bridge.can.cia402.frames`, the
velocity unit :func:`~firmware_bridge.can.cia402.od.velocity_per_wheel_radps`.
Wheel rad/s = drive units / (units per wheel rad/s, wheel sign applied).

The bench's per-drive start-up and stop checks (``hil bench --dut process``) read the
drive's traffic (:meth:`Cia402Frames.traffic`): its NMT heartbeats (alive), its TPDO1
statusword (the power state it reports: Operation enabled is running; Switch on
disabled, Ready to switch on, Switched on, or Quick stop active at velocity 0, stopped)
and the host's RPDO1 (target velocity, and the controlword's command, CiA 402-2
command coding, each time it changes: enable operation asks it to run, quick stop or
disable voltage to stop; after a stop the master keeps the RPDO alive with target 0).
"""

from __future__ import annotations

from collections.abc import Sequence

import can

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.cia402.config import Cia402DriveConfig
from firmware_bridge.can.cia402.od import PdoLayout, drive_model, velocity_per_wheel_radps
from firmware_bridge.config import VehicleConfig
from firmware_bridge.kinematics import body_speeds
from hil.dut.drive_frames import (
    OTHER,
    RUN,
    RUNNING,
    STOP,
    STOPPED,
    VEL,
    DriveFrames,
    DriveTraffic,
    TrafficWords,
    plain_frame,
)
from hil.sim.cia402.power import Command, command

#: the mapped objects read here (CiA 402-2: index, sub-index)
TARGET_VELOCITY = (0x60FF, 0)
VELOCITY_ACTUAL = (0x606C, 0)
CONTROLWORD = (0x6040, 0)
STATUSWORD = (0x6041, 0)
PS = f.PowerState
#: power states a drive reports once its stop is done (a quick stop also at velocity 0)
_STOPPED = frozenset({PS.SWITCH_ON_DISABLED, PS.READY_TO_SWITCH_ON, PS.SWITCHED_ON})
#: the controlword's command → what it asks of the drive
_ASKS = {Command.ENABLE_OPERATION: RUN, Command.QUICK_STOP: STOP,
         Command.DISABLE_VOLTAGE: STOP}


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
    reads_traffic = True

    def __init__(self, vehicle: VehicleConfig) -> None:
        super().__init__(vehicle)
        d = vehicle.drive
        assert isinstance(d, Cia402DriveConfig)  # chosen by drive.protocol
        model = drive_model(vehicle)
        ks = velocity_per_wheel_radps(d, vehicle.geometry.gear_ratio)
        self._k = (ks["left"], ks["right"])
        self._target = _Field(model.rpdo1, TARGET_VELOCITY)
        self._actual = _Field(model.tpdo1, VELOCITY_ACTUAL)
        self._controlword = _Field(model.rpdo1, CONTROLWORD)
        self._statusword = _Field(model.tpdo1, STATUSWORD)
        unit = "rpm" if d.velocity_unit == "rpm" else "increments/s"
        self.words = TrafficWords(vel="RPDO1 target velocity", unit=unit,
                                  run="Operation enabled (controlword enable operation)",
                                  stop="quick stop or disable voltage", report="statusword",
                                  keep_alive=True)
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


    def stop_frames(self) -> list[can.Message]:
        """Each drive's RPDO1 with target velocity 0 and the controlword's disable voltage,
        packed with the vehicle's mapping: the program started the drives, so they take
        it (the protocol's own stop sends only to drives its master started)."""
        layout = drive_model(self.vehicle).rpdo1
        values = {CONTROLWORD: int(f.Controlword.DISABLE_VOLTAGE), TARGET_VELOCITY: 0}
        payload = layout.codec.pack(*(values.get(e, 0) for e in layout.entries))
        return [can.Message(arbitration_id=f.COB_RPDO1 + n, data=payload, is_extended_id=False)
                for n in self.node_ids]

    def traffic(self, frames: Sequence[can.Message], t0: float) -> dict[str, DriveTraffic]:
        """NMT heartbeats, TPDO1 (statusword, velocity actual) and the host's RPDO1
        (target velocity; the controlword when it changes), decoded with the vehicle's
        PDO mapping; a frame that does not decode is left out (never raised on)."""
        out = {side: DriveTraffic(node, self.words)
               for side, node in zip(("left", "right"), self.node_ids, strict=True)}
        by_cob: dict[int, tuple[DriveTraffic, str]] = {}
        for tr in out.values():
            by_cob[f.COB_HEARTBEAT + tr.node_id] = (tr, "hb")
            by_cob[f.COB_TPDO1 + tr.node_id] = (tr, "tpdo")
            by_cob[f.COB_RPDO1 + tr.node_id] = (tr, "rpdo")
        last_cw: dict[int, int] = {}
        for m in frames:
            if not plain_frame(m):
                continue
            hit = by_cob.get(m.arbitration_id)
            if hit is None:
                continue
            tr, kind = hit
            t, data = m.timestamp - t0, m.data
            if kind == "hb":
                if len(data) == 1:
                    tr.heartbeats.append(t)
            elif kind == "tpdo":
                sw, vel = self._statusword.value(data), self._actual.value(data)
                if sw is None or vel is None:
                    continue
                tr.encoders.append(t)
                tr.reports.append((t, _reported(f.power_state(sw), vel)))
            else:
                cw, target = self._controlword.value(data), self._target.value(data)
                if cw is None or target is None:
                    continue
                tr.commands.append((t, VEL, float(target)))
                if last_cw.get(tr.node_id) != cw:
                    last_cw[tr.node_id] = cw
                    tr.commands.append((t, _ASKS.get(command(cw), OTHER), float(cw)))
        return out


def _reported(state: f.PowerState | None, velocity: int) -> str:
    """What a statusword (its power state) and the velocity actual value report."""
    if state is PS.OPERATION_ENABLED:
        return RUNNING
    if state in _STOPPED or (state is PS.QUICK_STOP_ACTIVE and velocity == 0):
        return STOPPED
    return OTHER


__all__ = ["CONTROLWORD", "STATUSWORD", "TARGET_VELOCITY", "VELOCITY_ACTUAL", "Cia402Frames"]
