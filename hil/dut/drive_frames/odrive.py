"""ODrive CAN Simple frames as the bench reads them (``drive.protocol: odrive_can_simple``).

Commands: Set_Input_Vel (float32 turns/s of the motor); feedback: Get_Encoder_Estimates
(position, velocity turns/s); both through :mod:`firmware_bridge.can.odrive.codec`.
Wheel rad/s = turns/s * 2 pi / (gear ratio * wheel sign).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import can

from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.odrive.config import OdriveDriveConfig
from firmware_bridge.config import VehicleConfig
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

TWO_PI = 2.0 * math.pi
#: the payload length of Set_Input_Vel and Get_Encoder_Estimates (two float32)
FF_BYTES = 8
_TRAFFIC = (oc.CMD_HEARTBEAT, oc.CMD_GET_ENCODER_ESTIMATES, oc.CMD_SET_INPUT_VEL,
            oc.CMD_SET_AXIS_STATE)
#: the bench's words for an ODrive's traffic (its stop: zero velocity, then IDLE, then
#: nothing)
WORDS = TrafficWords(vel="Set_Input_Vel", unit="turns/s", run="closed-loop control",
                     stop="IDLE", report="heartbeat")


class OdriveFrames(DriveFrames):
    """Set_Input_Vel and encoder estimates of the vehicle's two ODrives."""

    protocol = "odrive_can_simple"
    reads_traffic = True

    def __init__(self, vehicle: VehicleConfig) -> None:
        super().__init__(vehicle)
        d, g = vehicle.drive, vehicle.geometry
        self._k = (TWO_PI / (g.gear_ratio * d.wheel_signs.left),
                   TWO_PI / (g.gear_ratio * d.wheel_signs.right))
        self.command_ids = {oc.arbitration_id(n, oc.CMD_SET_INPUT_VEL): i
                            for i, n in enumerate(self.node_ids)}
        self.measured_ids = {oc.arbitration_id(n, oc.CMD_GET_ENCODER_ESTIMATES): i
                             for i, n in enumerate(self.node_ids)}

    def command_radps(self, side: int, data: bytes | bytearray) -> float | None:
        if len(data) != FF_BYTES:
            return None
        return oc.unpack_ff(bytes(data))[0] * self._k[side]

    def measured_radps(self, side: int, data: bytes | bytearray) -> float | None:
        if len(data) != FF_BYTES:
            return None
        return oc.unpack_ff(bytes(data))[1] * self._k[side]

    def traffic(self, frames: Sequence[can.Message], t0: float) -> dict[str, DriveTraffic]:
        """Heartbeats (their axis state: closed-loop control is running, IDLE stopped),
        encoder estimates and the host's Set_Input_Vel (turns/s) / Set_Axis_State,
        decoded for the vehicle's ODrive firmware generation; a frame that does not
        decode is left out (never raised on)."""
        d = self.vehicle.drive
        assert isinstance(d, OdriveDriveConfig)  # chosen by drive.protocol
        gen = oc.GENERATIONS[d.firmware]
        idle = int(gen.axis_state["IDLE"])  # type: ignore[misc]
        closed = int(gen.axis_state["CLOSED_LOOP_CONTROL"])  # type: ignore[misc]
        reported = {closed: RUNNING, idle: STOPPED}
        asked = {closed: RUN, idle: STOP}
        out = {side: DriveTraffic(node, WORDS)
               for side, node in zip(("left", "right"), self.node_ids, strict=True)}
        by_node = {x.node_id: x for x in out.values()}
        for m in frames:
            if not plain_frame(m):
                continue
            node, cmd = oc.split_id(m.arbitration_id)
            tr = by_node.get(node)
            if tr is None or cmd not in _TRAFFIC:
                continue
            t = m.timestamp - t0
            try:
                msg = gen.decode(cmd, bytes(m.data))
            except oc.FrameError:
                continue
            if isinstance(msg, oc.Heartbeat):
                tr.heartbeats.append(t)
                tr.reports.append((t, reported.get(msg.axis_state, OTHER)))
            elif isinstance(msg, oc.EncoderEstimates):
                tr.encoders.append(t)
            elif isinstance(msg, oc.SetInputVel):
                tr.commands.append((t, VEL, msg.vel_turns_s))
            elif isinstance(msg, oc.SetAxisState):
                state = int(msg.requested_state)
                tr.commands.append((t, asked.get(state, OTHER), float(state)))
        return out


__all__ = ["OdriveFrames"]
