"""The flight recorder's topics, their ROS 2 message definitions and CDR codecs.

Every topic is a ROS 2 message type (``ros2msg`` schema text embedded in the file,
CDR-encoded), so Foxglove and the ``ros2 bag`` tools open a recording without this
package. Standard types where one fits; ``qolo_msgs`` types built only of
``builtin_interfaces``/``std_msgs`` parts and primitives where none does:

======================  ===========================  =====================================
topic                   type                         what, when
======================  ===========================  =====================================
``/cmd_vel``            ``geometry_msgs/msg/Twist``  the limited command, every motion tick
``/odom``               ``nav_msgs/msg/Odometry``    dead reckoning from the drive feedback
``/can/tx``             ``can_msgs/msg/Frame``       every frame the controller sends
``/can/rx``             ``can_msgs/msg/Frame``       every frame it receives
``/qolo/adc``           ``qolo_msgs/msg/AdcSample``  every new raw ADC sample it reads
``/qolo/intent``        ``qolo_msgs/msg/Intent``     every intent tick (thumb pads included)
``/qolo/motion``        ``qolo_msgs/msg/MotionTick`` every motion tick: state and commands
``/qolo/transition``    ``qolo_msgs/msg/Transition`` every state change, typed fault cause
``/qolo/log``           ``std_msgs/msg/String``      the recorder's and calibration's notes
======================  ===========================  =====================================

Times: a message's ``log_time`` is when the controller handled it (the tick, in
Unix ns: the run's origin plus run time); ``/qolo/adc``'s header stamp is the
sample's own time. The hot topics are encoded with precompiled ``struct``\\ s (the
writer thread's cost); tests decode every one with ``mcap_ros2``'s own decoder.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

NS_PER_S = 1_000_000_000
#: CDR little-endian encapsulation header (ROS 2's default ``cdr`` encoding)
CDR_LE = b"\x00\x01\x00\x00"
_SEP = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"


def _msgdef(main: str, *deps: tuple[str, str]) -> str:
    """A ``ros2msg`` schema text: the main definition, then each dependency's."""
    parts = [main.rstrip("\n")]
    for name, text in deps:
        parts.append(f"{_SEP}\nMSG: {name}\n{text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


_DEP_TIME = ("builtin_interfaces/Time", _TIME)
_DEP_HEADER = ("std_msgs/Header", _HEADER)

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
CAN_FRAME = "can_msgs/msg/Frame"
ADC_SAMPLE = "qolo_msgs/msg/AdcSample"
INTENT = "qolo_msgs/msg/Intent"
MOTION_TICK = "qolo_msgs/msg/MotionTick"
TRANSITION = "qolo_msgs/msg/Transition"
STRING = "std_msgs/msg/String"

#: ros2msg text of every type, by type name
MSGDEFS: dict[str, str] = {
    TWIST: _msgdef("geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
                   ("geometry_msgs/Vector3", _VECTOR3)),
    ODOMETRY: _msgdef(
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        _DEP_HEADER, _DEP_TIME,
        ("geometry_msgs/PoseWithCovariance",
         "geometry_msgs/Pose pose\nfloat64[36] covariance\n"),
        ("geometry_msgs/Pose", ("geometry_msgs/Point position\n"
         "geometry_msgs/Quaternion orientation\n")),
        ("geometry_msgs/Point", _VECTOR3),
        ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
        ("geometry_msgs/TwistWithCovariance",
         "geometry_msgs/Twist twist\nfloat64[36] covariance\n"),
        ("geometry_msgs/Twist", ("geometry_msgs/Vector3 linear\n"
         "geometry_msgs/Vector3 angular\n")),
        ("geometry_msgs/Vector3", _VECTOR3)),
    CAN_FRAME: _msgdef("std_msgs/Header header\nuint32 id\nbool is_rtr\nbool is_extended\n"
                       "bool is_error\nuint8 dlc\nuint8[8] data\n", _DEP_HEADER, _DEP_TIME),
    ADC_SAMPLE: _msgdef(
        "# One raw sample of every ADC channel; header.stamp is when it was taken.\n"
        "# values are in ADC units (mV on the reference board), in the channel order\n"
        "# of the recording's metadata (qolo.adc_channels).\n"
        "std_msgs/Header header\nfloat64[] values\n", _DEP_HEADER, _DEP_TIME),
    INTENT: _msgdef(
        "# One intent tick of the controller (stamp: the tick).\n"
        "builtin_interfaces/Time stamp\nfloat64 pressure\nfloat64 cop\nfloat64 v_ref_mps\n"
        "float64 omega_ref_radps\nfloat64 thumb_left\nfloat64 thumb_right\nbool active\n"
        "bool neutral\nbool gate_open\nbool new_sample\n", _DEP_TIME),
    MOTION_TICK: _msgdef(
        "# One motion tick: the state after it and the commands it sent (rad/s at the\n"
        "# wheel), the drives' measured wheel speeds, frames sent per drive.\n"
        "builtin_interfaces/Time stamp\nuint8 state\nfloat64 v_cmd_mps\n"
        "float64 omega_cmd_radps\nfloat64 wheel_left_cmd_radps\n"
        "float64 wheel_right_cmd_radps\nfloat64 wheel_left_meas_radps\n"
        "float64 wheel_right_meas_radps\nuint8 frames_left\nuint8 frames_right\n", _DEP_TIME),
    TRANSITION: _msgdef(
        "# A state change; fault_kind is empty when it is not a fault.\n"
        "builtin_interfaces/Time stamp\nstring src\nstring dst\nstring reason\n"
        "string fault_kind\nuint8 fault_code\nstring fault_subject\nstring fault_detail\n",
        _DEP_TIME),
    STRING: "string data\n",
}

TOPIC_TYPES: dict[str, str] = {
    "/cmd_vel": TWIST, "/odom": ODOMETRY, "/can/tx": CAN_FRAME, "/can/rx": CAN_FRAME,
    "/qolo/adc": ADC_SAMPLE, "/qolo/intent": INTENT, "/qolo/motion": MOTION_TICK,
    "/qolo/transition": TRANSITION, "/qolo/log": STRING,
}


def split_ns(t_ns: int) -> tuple[int, int]:
    """``builtin_interfaces/Time`` (sec, nanosec) of Unix ns ``t_ns``."""
    sec, nsec = divmod(t_ns, NS_PER_S)
    return sec, nsec


# -- fixed layouts (offsets after the 4-byte encapsulation; alignment as CDR's) --------
#: Twist: six float64
_TWIST = struct.Struct("<4s6d")
#: can_msgs/Frame with an empty frame_id: stamp, len 1 + NUL, pad, id, 3 bools, dlc, data
_FRAME = struct.Struct("<4siII1s3xI???B8s")
#: Intent: stamp, six float64, four bools
_INTENT = struct.Struct("<4siI6d????")
#: MotionTick: stamp, state, pad to 8, six float64, two uint8
_MOTION = struct.Struct("<4siIB7x6dBB")
#: AdcSample prefix with an empty frame_id: stamp, len 1 + NUL, pad, count, pad to 8
_ADC_HEAD = struct.Struct("<4siII1s3xI4x")


def encode_twist(v_mps: float, omega_radps: float) -> bytes:
    return _TWIST.pack(CDR_LE, v_mps, 0.0, 0.0, 0.0, 0.0, omega_radps)


def encode_frame(t_unix_ns: int, can_id: int, is_rtr: bool, is_extended: bool,
                 is_error: bool, data: bytes) -> bytes:
    """A ``can_msgs/Frame`` (``data`` up to 8 bytes; dlc = its length)."""
    sec, nsec = split_ns(t_unix_ns)
    return _FRAME.pack(CDR_LE, sec, nsec, 1, b"\0", can_id, is_rtr, is_extended, is_error,
                       len(data), data)


def encode_intent(t_unix_ns: int, pressure: float, cop: float, v_ref: float, omega_ref: float,
                  thumb_left: float, thumb_right: float, active: bool, neutral: bool,
                  gate_open: bool, new_sample: bool) -> bytes:
    sec, nsec = split_ns(t_unix_ns)
    return _INTENT.pack(CDR_LE, sec, nsec, pressure, cop, v_ref, omega_ref, thumb_left,
                        thumb_right, active, neutral, gate_open, new_sample)


def encode_motion(t_unix_ns: int, state: int, v: float, omega: float, left: float,
                  right: float, left_meas: float, right_meas: float, frames_left: int,
                  frames_right: int) -> bytes:
    sec, nsec = split_ns(t_unix_ns)
    return _MOTION.pack(CDR_LE, sec, nsec, state, v, omega, left, right, left_meas,
                        right_meas, frames_left, frames_right)


def encode_adc(t_unix_ns: int, values: tuple[float, ...]) -> bytes:
    sec, nsec = split_ns(t_unix_ns)
    n = len(values)
    return _ADC_HEAD.pack(CDR_LE, sec, nsec, 1, b"\0", n) + struct.pack(f"<{n}d", *values)


class _Cdr:
    """A small CDR (little-endian) writer for the variable-length, rare messages."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def _align(self, n: int) -> None:
        self.buf += b"\0" * (-len(self.buf) % n)

    def put(self, fmt: str, *values: object) -> _Cdr:
        """Pack ``values`` (one struct format of fields of the same alignment), aligned
        to its first field."""
        self._align(struct.calcsize("<" + fmt.lstrip("0123456789")[0]))
        self.buf += struct.pack("<" + fmt, *values)
        return self

    def string(self, text: str) -> _Cdr:
        raw = text.encode("utf-8") + b"\0"
        self.put("I", len(raw))
        self.buf += raw
        return self

    def bytes(self) -> bytes:
        return CDR_LE + bytes(self.buf)


def encode_transition(t_unix_ns: int, src: str, dst: str, reason: str, fault_kind: str,
                      fault_code: int, fault_subject: str, fault_detail: str) -> bytes:
    sec, nsec = split_ns(t_unix_ns)
    w = _Cdr().put("iI", sec, nsec).string(src).string(dst).string(reason).string(fault_kind)
    return w.put("B", fault_code).string(fault_subject).string(fault_detail).bytes()


def encode_string(text: str) -> bytes:
    return _Cdr().string(text).bytes()


_COV0 = (0.0,) * 36


def encode_odometry(t_unix_ns: int, x_m: float, y_m: float, heading_rad: float,
                    v_mps: float, omega_radps: float) -> bytes:
    """``nav_msgs/Odometry`` in frame ``odom`` of ``base_link`` (planar: yaw only)."""
    sec, nsec = split_ns(t_unix_ns)
    w = _Cdr().put("iI", sec, nsec).string("odom").string("base_link")
    w.put("7d", x_m, y_m, 0.0, 0.0, 0.0, math.sin(heading_rad / 2), math.cos(heading_rad / 2))
    w.put("36d", *_COV0)
    w.put("6d", v_mps, 0.0, 0.0, 0.0, 0.0, omega_radps)
    w.put("36d", *_COV0)
    return w.bytes()


# -- decoders of the topics a replay reads (the inverse of the encoders) ----------------
@dataclass(frozen=True, slots=True)
class MotionRecord:
    """One decoded ``/qolo/motion`` message (``t_ns``: Unix ns)."""

    t_ns: int
    state: int
    v_cmd_mps: float
    omega_cmd_radps: float
    wheel_left_cmd_radps: float
    wheel_right_cmd_radps: float
    wheel_left_meas_radps: float
    wheel_right_meas_radps: float
    frames_left: int
    frames_right: int


def _check(data: bytes, size: int, what: str) -> None:
    if len(data) < size or data[:4] != CDR_LE:
        raise ValueError(f"{what}: not a little-endian CDR message of {size} bytes")


def decode_motion(data: bytes, origin_ns: int = 0) -> MotionRecord:
    """A ``/qolo/motion`` message, its time minus ``origin_ns`` (ns)."""
    _check(data, _MOTION.size, MOTION_TICK)
    _, sec, nsec, *rest = _MOTION.unpack_from(data)
    return MotionRecord(sec * NS_PER_S + nsec - origin_ns, *rest)


def decode_intent_stamp(data: bytes) -> int:
    """The tick time (Unix ns) of an ``/qolo/intent`` message."""
    _check(data, _INTENT.size, INTENT)
    _, sec, nsec = struct.unpack_from("<4siI", data)
    return int(sec * NS_PER_S + nsec)


def decode_intent_refs(data: bytes) -> tuple[float, float]:
    """(v_ref_mps, omega_ref_radps) of an ``/qolo/intent`` message."""
    _check(data, _INTENT.size, INTENT)
    fields = _INTENT.unpack_from(data)
    return fields[5], fields[6]


def decode_adc(data: bytes) -> tuple[int, tuple[float, ...]]:
    """(sample time in Unix ns, values) of an ``/qolo/adc`` message."""
    _check(data, _ADC_HEAD.size, ADC_SAMPLE)
    _, sec, nsec, strlen, _, n = _ADC_HEAD.unpack_from(data)
    if strlen != 1 or len(data) != _ADC_HEAD.size + 8 * n:
        raise ValueError(f"{ADC_SAMPLE}: unexpected layout")
    return sec * NS_PER_S + nsec, struct.unpack_from(f"<{n}d", data, _ADC_HEAD.size)


def decode_frame(data: bytes) -> tuple[int, int, bool, bool, bool, bytes]:
    """(stamp Unix ns, id, is_rtr, is_extended, is_error, data) of a ``can_msgs/Frame``."""
    _check(data, _FRAME.size, CAN_FRAME)
    _, sec, nsec, strlen, _, can_id, rtr, ext, err, dlc, payload = _FRAME.unpack_from(data)
    if strlen != 1 or dlc > 8:
        raise ValueError(f"{CAN_FRAME}: unexpected layout")
    return sec * NS_PER_S + nsec, can_id, rtr, ext, err, payload[:dlc]


__all__ = ["ADC_SAMPLE", "CAN_FRAME", "INTENT", "MOTION_TICK", "MSGDEFS", "ODOMETRY",
           "STRING", "TOPIC_TYPES", "TRANSITION", "TWIST", "MotionRecord", "decode_adc",
           "decode_frame", "decode_intent_refs", "decode_intent_stamp", "decode_motion", "encode_adc",
           "encode_frame", "encode_intent", "encode_motion", "encode_odometry",
           "encode_string", "encode_transition", "encode_twist", "split_ns"]
