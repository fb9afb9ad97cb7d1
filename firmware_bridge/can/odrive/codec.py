"""ODrive "CAN Simple" protocol codec, per firmware generation (0.5, 0.6), no I/O.

``arbitration_id = node_id << 5 | cmd_id``, 11-bit standard ids, little-endian
payloads. Velocities are in motor turns/s, positions in motor turns. What
differs between the generations (:class:`Generation`, :data:`GENERATIONS`): the
Heartbeat's bytes 5..7, the length of Clear_Errors (0.5: none, 0.6: 1 byte,
Identify), and the Axis_Error bit names (0.5: the axis's AxisError, 0.6:
ODriveError). Sources: ODrive's 0.5.6 firmware (``tools/odrive-cansimple.dbc``,
``Firmware/communication/can/can_simple.cpp``, ``tools/odrive/enums.py``) and, for
0.6, the vendor's ``odrive`` package (``odrive.enums``) and the CAN messages
ODrive generates from its 0.6 DBC (``ODriveArduino/src/can_simple_messages.hpp``).
The frames are described independently by one DBC per generation beside this
module; tests prove these ``struct`` codecs byte-identical to cantools.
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



class AxisState(IntEnum):
    """Axis states of firmware 0.6 (``odrive.enums.AxisState`` of the 0.6 package, and
    the 0.6 DBC's value table, which keep SENSORLESS_CONTROL = 5 from 0.5.1); 0.5.6
    has the same values up to 13 without 5 (:class:`AxisState05`)."""

    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    SENSORLESS_CONTROL = 5
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13
    ANTICOGGING_CALIBRATION = 14
    HARMONIC_CALIBRATION = 15
    HARMONIC_CALIBRATION_COMMUTATION = 16


class AxisState05(IntEnum):
    """Axis states of firmware 0.5 (0.5.6 ``tools/odrive/enums.py``)."""

    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13


class ControlMode(IntEnum):
    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2
    POS_FILTER = 3
    MIX_CHANNELS = 4
    TRAP_TRAJ = 5
    TORQUE_RAMP = 6
    MIRROR = 7
    TUNING = 8


class AxisError(IntFlag):
    """The Heartbeat's Axis_Error on firmware 0.6: ``ODriveError`` bits (the 0.6
    package's ``odrive.enums.ODriveError``)."""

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
    DC_BUS_OVER_CURRENT = 0x400
    DC_BUS_OVER_REGEN_CURRENT = 0x800
    CURRENT_LIMIT_VIOLATION = 0x1000
    MOTOR_OVER_TEMP = 0x2000
    INVERTER_OVER_TEMP = 0x4000
    VELOCITY_LIMIT_VIOLATION = 0x8000
    POSITION_LIMIT_VIOLATION = 0x10000
    REQUESTED_CURRENT_TOO_HIGH = 0x20000
    WATCHDOG_TIMER_EXPIRED = 0x1000000
    ESTOP_REQUESTED = 0x2000000
    SPINOUT_DETECTED = 0x4000000
    BRAKE_RESISTOR_DISARMED = 0x8000000
    THERMISTOR_DISCONNECTED = 0x10000000
    CALIBRATION_ERROR = 0x40000000


class AxisError05(IntFlag):
    """The Heartbeat's Axis_Error on firmware 0.5: the axis's ``AxisError`` bits
    (0.5.6 ``tools/odrive/enums.py`` and ``tools/odrive-cansimple.dbc``)."""

    NONE = 0
    INVALID_STATE = 0x1
    MOTOR_FAILED = 0x40
    SENSORLESS_ESTIMATOR_FAILED = 0x80
    ENCODER_FAILED = 0x100
    CONTROLLER_FAILED = 0x200
    WATCHDOG_TIMER_EXPIRED = 0x800
    MIN_ENDSTOP_PRESSED = 0x1000
    MAX_ENDSTOP_PRESSED = 0x2000
    ESTOP_REQUESTED = 0x4000
    HOMING_WITHOUT_ENDSTOP = 0x20000
    OVER_TEMP = 0x40000
    UNKNOWN_POSITION = 0x80000


def error_names(err: int, table: type[IntFlag] = AxisError) -> str:
    """The names of the bits set in an axis error per ``table`` (a generation's
    :attr:`Generation.axis_error`), ``|``-joined; unnamed bits as hex
    (``DRV_FAULT|0x800``); "" for 0."""
    if not err:
        return ""
    members = [f for f in table if f.value]  # type: ignore[attr-defined]
    names = [str(f.name) for f in members if err & f.value]
    rest = err & ~sum(f.value for f in members)
    if rest:
        names.append(f"0x{rest:X}")
    return "|".join(names)


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Heartbeat (drive -> host). Bytes 0..4 are the same in both generations
    (Axis_Error u32, Axis_State u8); bytes 5..7 differ: 0.6 sends
    Procedure_Result (byte 5) and Trajectory_Done_Flag (bit 48); 0.5 sends the
    motor, encoder and controller error flags (bits 40, 48, 56) and
    Trajectory_Done_Flag (bit 63). Fields of the other generation stay 0."""

    axis_error: int
    axis_state: int
    procedure_result: int = 0       # 0.6
    trajectory_done: int = 0        # both (one bit)
    motor_error_flag: int = 0       # 0.5 (one bit)
    encoder_error_flag: int = 0     # 0.5 (one bit)
    controller_error_flag: int = 0  # 0.5 (one bit)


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
    identify: int = 0  # 0.6 only (0.5's Clear_Errors has no payload)


OdriveMessage = (
    Heartbeat | Estop | SetAxisState | EncoderEstimates | SetControllerMode | SetInputVel
    | ClearErrors
)

_HB_HEAD = struct.Struct("<IB")
_U32X4 = struct.Struct("<I4x")   # Set_Axis_State: u32 in an 8-byte frame (both generations)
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


@dataclass(frozen=True)
class Generation:
    """One ODrive firmware generation's CAN Simple frames and tables.

    Attributes:
        name: ``"0.5"`` or ``"0.6"`` (vehicle ``drive.firmware``).
        dlc: payload length of each known command.
        axis_error: the Heartbeat's Axis_Error bit names.
        axis_state: the axis states.
        dbc_file: the DBC of this generation, beside this module.
    """

    name: str
    dlc: dict[int, int]
    axis_error: type[IntFlag]
    axis_state: type[IntEnum]
    dbc_file: str

    @property
    def watchdog_bit(self) -> int:
        """Axis_Error bit of an expired command watchdog."""
        return int(self.axis_error["WATCHDOG_TIMER_EXPIRED"])  # type: ignore[misc]

    @property
    def estop_bit(self) -> int:
        """Axis_Error bit of an Estop."""
        return int(self.axis_error["ESTOP_REQUESTED"])  # type: ignore[misc]

    def error_names(self, err: int) -> str:
        """:func:`error_names` with this generation's table."""
        return error_names(err, self.axis_error)

    def state_name(self, state: int) -> str:
        """The axis state's name, or ``state N``."""
        try:
            return str(self.axis_state(state).name)
        except ValueError:
            return f"state {state}"

    def pack_heartbeat(self, axis_error: int, axis_state: int, procedure_result: int = 0,
                       trajectory_done: int = 0, motor_error_flag: int = 0,
                       encoder_error_flag: int = 0, controller_error_flag: int = 0) -> bytes:
        """The 8-byte Heartbeat payload of this generation."""
        head = _HB_HEAD.pack(axis_error, axis_state)
        if self is GEN_0_5:
            return head + bytes((motor_error_flag & 1, encoder_error_flag & 1,
                                 (controller_error_flag & 1) | (trajectory_done & 1) << 7))
        return head + bytes((procedure_result, trajectory_done & 1, 0))

    def encode(self, msg: OdriveMessage) -> tuple[int, bytes]:
        """(cmd_id, payload) of a message in this generation's layout."""
        if isinstance(msg, SetInputVel):
            return CMD_SET_INPUT_VEL, _FF.pack(msg.vel_turns_s, msg.torque_ff_nm)
        if isinstance(msg, EncoderEstimates):
            return CMD_GET_ENCODER_ESTIMATES, _FF.pack(msg.pos_turns, msg.vel_turns_s)
        if isinstance(msg, Heartbeat):
            return CMD_HEARTBEAT, self.pack_heartbeat(
                msg.axis_error, msg.axis_state, msg.procedure_result, msg.trajectory_done,
                msg.motor_error_flag, msg.encoder_error_flag, msg.controller_error_flag)
        if isinstance(msg, SetAxisState):
            return CMD_SET_AXIS_STATE, _U32X4.pack(msg.requested_state)
        if isinstance(msg, SetControllerMode):
            return CMD_SET_CONTROLLER_MODE, _II.pack(msg.control_mode, msg.input_mode)
        if isinstance(msg, ClearErrors):
            return CMD_CLEAR_ERRORS, b"" if self is GEN_0_5 else _U8.pack(msg.identify)
        if isinstance(msg, Estop):
            return CMD_ESTOP, b""
        raise TypeError(f"not an ODrive message: {msg!r}")

    def decode(self, cmd_id: int, data: bytes) -> OdriveMessage:
        """Decode a payload for a known command.

        Raises:
            FrameError: unknown command id or wrong payload length.
        """
        want = self.dlc.get(cmd_id)
        if want is None:
            raise FrameError(f"unknown ODrive command id 0x{cmd_id:03X}")
        if len(data) != want:
            raise FrameError(f"command 0x{cmd_id:03X}: expected {want} bytes, got {len(data)}")
        if cmd_id == CMD_SET_INPUT_VEL:
            return SetInputVel(*_FF.unpack(data))
        if cmd_id == CMD_GET_ENCODER_ESTIMATES:
            return EncoderEstimates(*_FF.unpack(data))
        if cmd_id == CMD_HEARTBEAT:
            err, state = _HB_HEAD.unpack_from(data)
            b5, b6, b7 = data[5], data[6], data[7]
            if self is GEN_0_5:
                return Heartbeat(err, state, trajectory_done=b7 >> 7, motor_error_flag=b5 & 1,
                                 encoder_error_flag=b6 & 1, controller_error_flag=b7 & 1)
            return Heartbeat(err, state, procedure_result=b5, trajectory_done=b6 & 1)
        if cmd_id == CMD_SET_AXIS_STATE:
            return SetAxisState(_U32X4.unpack(data)[0])
        if cmd_id == CMD_SET_CONTROLLER_MODE:
            return SetControllerMode(*_II.unpack(data))
        if cmd_id == CMD_CLEAR_ERRORS:
            return ClearErrors() if self is GEN_0_5 else ClearErrors(_U8.unpack(data)[0])
        return Estop()


_DLC_COMMON = {
    CMD_HEARTBEAT: 8,
    CMD_ESTOP: 0,
    CMD_SET_AXIS_STATE: 8,
    CMD_GET_ENCODER_ESTIMATES: 8,
    CMD_SET_CONTROLLER_MODE: 8,
    CMD_SET_INPUT_VEL: 8,
}
#: firmware 0.5.x: 0.5.6 ``tools/odrive-cansimple.dbc`` and ``can_simple.cpp``
GEN_0_5 = Generation("0.5", {**_DLC_COMMON, CMD_CLEAR_ERRORS: 0}, AxisError05, AxisState05,
                     "odrive_cansimple_0.5.dbc")
#: firmware 0.6.x: the vendor's 0.6 CAN Simple DBC (as ``ODriveArduino``'s generated
#: ``can_simple_messages.hpp``) and the 0.6 ``odrive.enums``
GEN_0_6 = Generation("0.6", {**_DLC_COMMON, CMD_CLEAR_ERRORS: 1}, AxisError, AxisState,
                     "odrive_cansimple_0.6.dbc")
#: ``drive.firmware`` -> generation
GENERATIONS: dict[str, Generation] = {"0.5": GEN_0_5, "0.6": GEN_0_6}

#: 0.6 defaults of the module-level helpers below (the simulator tests and benchmarks)
DLC = GEN_0_6.dlc


def arbitration_id(node_id: int, cmd_id: int) -> int:
    """``node_id << 5 | cmd_id``."""
    return (node_id << NODE_SHIFT) | cmd_id


def split_id(arb_id: int) -> tuple[int, int]:
    """(node_id, cmd_id) of an arbitration id."""
    return arb_id >> NODE_SHIFT, arb_id & CMD_MASK


def pack_set_input_vel(vel_turns_s: float, torque_ff_nm: float = 0.0) -> bytes:
    """Hot path: the 8-byte payload of Set_Input_Vel (both generations)."""
    return _FF.pack(vel_turns_s, torque_ff_nm)


def pack_encoder_estimates(pos_turns: float, vel_turns_s: float) -> bytes:
    """Hot path: the 8-byte payload of Get_Encoder_Estimates (both generations)."""
    return _FF.pack(pos_turns, vel_turns_s)


def pack_heartbeat(axis_error: int, axis_state: int, procedure_result: int = 0,
                   trajectory_done: int = 0) -> bytes:
    """The 8-byte Heartbeat payload of firmware 0.6."""
    return GEN_0_6.pack_heartbeat(axis_error, axis_state, procedure_result, trajectory_done)


def unpack_heartbeat(data: bytes) -> tuple[int, int, int, int]:
    """(axis_error, axis_state, procedure_result, trajectory_done) of a 0.6 Heartbeat."""
    hb = GEN_0_6.decode(CMD_HEARTBEAT, bytes(data))
    assert isinstance(hb, Heartbeat)
    return hb.axis_error, hb.axis_state, hb.procedure_result, hb.trajectory_done


def unpack_ff(data: bytes) -> tuple[float, float]:
    """Hot path: two little-endian float32 (Set_Input_Vel, Get_Encoder_Estimates)."""
    return _FF.unpack(data)  # type: ignore[return-value]


def encode(msg: OdriveMessage) -> tuple[int, bytes]:
    """(cmd_id, payload) of a message, firmware 0.6 (:meth:`Generation.encode`)."""
    return GEN_0_6.encode(msg)


def decode(cmd_id: int, data: bytes) -> OdriveMessage:
    """Decode a firmware 0.6 payload (:meth:`Generation.decode`). Raises FrameError."""
    return GEN_0_6.decode(cmd_id, data)
