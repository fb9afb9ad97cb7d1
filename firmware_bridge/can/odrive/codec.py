"""ODrive "CAN Simple" protocol codec (firmware 0.6 frame layout), no I/O.

``arbitration_id = node_id << 5 | cmd_id``, 11-bit standard ids, little-endian
payloads. Velocities are in motor turns/s, positions in motor turns. The frames
are described independently by ``odrive_can_simple.dbc`` beside this module;
tests prove these precompiled ``struct`` codecs byte-identical to cantools.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

NODE_SHIFT = 5
CMD_MASK = 0x1F
MAX_NODE_ID = 0x3F

CMD_HEARTBEAT = 0x001
CMD_ESTOP = 0x002
CMD_SET_AXIS_STATE = 0x007
CMD_GET_ENCODER_ESTIMATES = 0x009
CMD_SET_CONTROLLER_MODE = 0x00B
CMD_SET_INPUT_VEL = 0x00D
CMD_CLEAR_ERRORS = 0x018

#: the DBC / documentation name of each known command
COMMAND_NAMES = {
    CMD_HEARTBEAT: "Heartbeat",
    CMD_ESTOP: "Estop",
    CMD_SET_AXIS_STATE: "Set_Axis_State",
    CMD_GET_ENCODER_ESTIMATES: "Get_Encoder_Estimates",
    CMD_SET_CONTROLLER_MODE: "Set_Controller_Mode",
    CMD_SET_INPUT_VEL: "Set_Input_Vel",
    CMD_CLEAR_ERRORS: "Clear_Errors",
}

#: payload length (DLC) of each known command
DLC = {
    CMD_HEARTBEAT: 8,
    CMD_ESTOP: 0,
    CMD_SET_AXIS_STATE: 4,
    CMD_GET_ENCODER_ESTIMATES: 8,
    CMD_SET_CONTROLLER_MODE: 8,
    CMD_SET_INPUT_VEL: 8,
    CMD_CLEAR_ERRORS: 1,
}


class AxisState(IntEnum):
    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8


class ControlMode(IntEnum):
    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2


class AxisError(IntFlag):
    """ODrive 0.6 ``ODriveError`` bits used here."""

    NONE = 0
    INITIALIZING = 0x1
    SYSTEM_LEVEL = 0x2
    TIMING_ERROR = 0x4
    MISSING_ESTIMATE = 0x8
    BAD_CONFIG = 0x10
    DRV_FAULT = 0x20
    MISSING_INPUT = 0x40
    DC_BUS_OVER_VOLTAGE = 0x100
    DC_BUS_UNDER_VOLTAGE = 0x200
    WATCHDOG_TIMER_EXPIRED = 0x1000000
    ESTOP_REQUESTED = 0x2000000


def error_names(err: int) -> str:
    """The names of the bits set in an axis error, ``|``-joined; unnamed bits as
    hex (``DRV_FAULT|0x800``); "" for 0."""
    if not err:
        return ""
    names = [f.name for f in AxisError if f.value and err & f.value and f.name]
    rest = err & ~sum(f.value for f in AxisError)
    if rest:
        names.append(f"0x{rest:X}")
    return "|".join(names)


@dataclass(frozen=True, slots=True)
class Heartbeat:
    axis_error: int
    axis_state: int
    procedure_result: int = 0
    trajectory_done: int = 0


@dataclass(frozen=True, slots=True)
class Estop:
    pass


@dataclass(frozen=True, slots=True)
class SetAxisState:
    requested_state: int


@dataclass(frozen=True, slots=True)
class EncoderEstimates:
    pos_turns: float
    vel_turns_s: float


@dataclass(frozen=True, slots=True)
class SetControllerMode:
    control_mode: int
    input_mode: int


@dataclass(frozen=True, slots=True)
class SetInputVel:
    vel_turns_s: float
    torque_ff_nm: float = 0.0


@dataclass(frozen=True, slots=True)
class ClearErrors:
    identify: int = 0


OdriveMessage = (
    Heartbeat | Estop | SetAxisState | EncoderEstimates | SetControllerMode | SetInputVel
    | ClearErrors
)

_HB = struct.Struct("<IBBBx")
_U32 = struct.Struct("<I")
_FF = struct.Struct("<ff")
_II = struct.Struct("<II")
_U8 = struct.Struct("<B")

CMD_OF = {
    Heartbeat: CMD_HEARTBEAT,
    Estop: CMD_ESTOP,
    SetAxisState: CMD_SET_AXIS_STATE,
    EncoderEstimates: CMD_GET_ENCODER_ESTIMATES,
    SetControllerMode: CMD_SET_CONTROLLER_MODE,
    SetInputVel: CMD_SET_INPUT_VEL,
    ClearErrors: CMD_CLEAR_ERRORS,
}


class FrameError(ValueError):
    """A frame is not a valid ODrive CAN Simple frame (unknown id, wrong length)."""


def arbitration_id(node_id: int, cmd_id: int) -> int:
    """``node_id << 5 | cmd_id``."""
    return (node_id << NODE_SHIFT) | cmd_id


def split_id(arb_id: int) -> tuple[int, int]:
    """(node_id, cmd_id) of an arbitration id."""
    return arb_id >> NODE_SHIFT, arb_id & CMD_MASK


def pack_set_input_vel(vel_turns_s: float, torque_ff_nm: float = 0.0) -> bytes:
    """Hot path: the 8-byte payload of Set_Input_Vel."""
    return _FF.pack(vel_turns_s, torque_ff_nm)


def pack_encoder_estimates(pos_turns: float, vel_turns_s: float) -> bytes:
    """Hot path: the 8-byte payload of Get_Encoder_Estimates."""
    return _FF.pack(pos_turns, vel_turns_s)


def pack_heartbeat(axis_error: int, axis_state: int, procedure_result: int = 0,
                   trajectory_done: int = 0) -> bytes:
    """Hot path: the 8-byte payload of Heartbeat."""
    return _HB.pack(axis_error, axis_state, procedure_result, trajectory_done)


def unpack_heartbeat(data: bytes) -> tuple[int, int, int, int]:
    """Hot path: (axis_error, axis_state, procedure_result, trajectory_done) of a Heartbeat."""
    return _HB.unpack(data)  # type: ignore[return-value]


def unpack_ff(data: bytes) -> tuple[float, float]:
    """Hot path: two little-endian float32 (Set_Input_Vel, Get_Encoder_Estimates)."""
    return _FF.unpack(data)  # type: ignore[return-value]


def encode(msg: OdriveMessage) -> tuple[int, bytes]:
    """(cmd_id, payload) of a message."""
    if isinstance(msg, SetInputVel):
        return CMD_SET_INPUT_VEL, _FF.pack(msg.vel_turns_s, msg.torque_ff_nm)
    if isinstance(msg, EncoderEstimates):
        return CMD_GET_ENCODER_ESTIMATES, _FF.pack(msg.pos_turns, msg.vel_turns_s)
    if isinstance(msg, Heartbeat):
        return CMD_HEARTBEAT, _HB.pack(
            msg.axis_error, msg.axis_state, msg.procedure_result, msg.trajectory_done
        )
    if isinstance(msg, SetAxisState):
        return CMD_SET_AXIS_STATE, _U32.pack(msg.requested_state)
    if isinstance(msg, SetControllerMode):
        return CMD_SET_CONTROLLER_MODE, _II.pack(msg.control_mode, msg.input_mode)
    if isinstance(msg, ClearErrors):
        return CMD_CLEAR_ERRORS, _U8.pack(msg.identify)
    if isinstance(msg, Estop):
        return CMD_ESTOP, b""
    raise TypeError(f"not an ODrive message: {msg!r}")


def decode(cmd_id: int, data: bytes) -> OdriveMessage:
    """Decode a payload for a known command.

    Raises:
        FrameError: unknown command id or wrong payload length.
    """
    want = DLC.get(cmd_id)
    if want is None:
        raise FrameError(f"unknown ODrive command id 0x{cmd_id:03X}")
    if len(data) != want:
        raise FrameError(f"command 0x{cmd_id:03X}: expected {want} bytes, got {len(data)}")
    if cmd_id == CMD_SET_INPUT_VEL:
        return SetInputVel(*_FF.unpack(data))
    if cmd_id == CMD_GET_ENCODER_ESTIMATES:
        return EncoderEstimates(*_FF.unpack(data))
    if cmd_id == CMD_HEARTBEAT:
        return Heartbeat(*_HB.unpack(data))
    if cmd_id == CMD_SET_AXIS_STATE:
        return SetAxisState(_U32.unpack(data)[0])
    if cmd_id == CMD_SET_CONTROLLER_MODE:
        return SetControllerMode(*_II.unpack(data))
    if cmd_id == CMD_CLEAR_ERRORS:
        return ClearErrors(_U8.unpack(data)[0])
    return Estop()
