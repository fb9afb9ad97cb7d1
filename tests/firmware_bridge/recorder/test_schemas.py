"""The recorder's hand-made CDR encoders against mcap_ros2's own decoder (the schema
texts parsed by the library: a second, independent reading of every layout)."""

from __future__ import annotations

import math

import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from firmware_bridge.recorder import schemas as s

T_NS = 1_700_000_123_456_789_012


def _decode(type_name: str, data: bytes):
    schema = Schema(id=1, name=type_name, encoding="ros2msg",
                    data=s.MSGDEFS[type_name].encode())
    dec = DecoderFactory().decoder_for("cdr", schema)
    assert dec is not None
    return dec(data)


def test_twist() -> None:
    m = _decode(s.TWIST, s.encode_twist(1.25, -0.5))
    assert (m.linear.x, m.linear.y, m.angular.z) == (1.25, 0.0, -0.5)


@pytest.mark.parametrize("payload", [b"", b"\x01", bytes(range(8))])
def test_can_frame(payload: bytes) -> None:
    data = s.encode_frame(T_NS, 0x7E0, False, True, False, payload)
    m = _decode(s.CAN_FRAME, data)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(T_NS, 10**9)
    assert (m.id, m.is_rtr, m.is_extended, m.is_error, m.dlc) == (0x7E0, False, True, False,
                                                                 len(payload))
    assert bytes(m.data)[:len(payload)] == payload
    assert s.decode_frame(data) == (T_NS, 0x7E0, False, True, False, payload)


def test_adc_sample() -> None:
    vals = (1.5, 2.25, -3.0, 4e3, 0.0, 1e-9, 4990.0)
    data = s.encode_adc(T_NS, vals)
    m = _decode(s.ADC_SAMPLE, data)
    assert tuple(m.values) == vals
    assert m.header.stamp.nanosec == T_NS % 10**9
    assert s.decode_adc(data) == (T_NS, vals)


def test_intent() -> None:
    data = s.encode_intent(T_NS, 1200.0, -0.25, 0.7, 0.1, 10.0, 20.0, True, False, True, True)
    m = _decode(s.INTENT, data)
    assert (m.pressure, m.cop, m.v_ref_mps, m.omega_ref_radps, m.thumb_left,
            m.thumb_right) == (1200.0, -0.25, 0.7, 0.1, 10.0, 20.0)
    assert (m.active, m.neutral, m.gate_open, m.new_sample) == (True, False, True, True)
    assert s.decode_intent_stamp(data) == T_NS


def test_motion() -> None:
    data = s.encode_motion(T_NS, 3, 0.5, -0.25, 3.1, 3.3, 3.0, 3.2, 1, 1)
    m = _decode(s.MOTION_TICK, data)
    assert (m.state, m.v_cmd_mps, m.omega_cmd_radps, m.wheel_left_cmd_radps,
            m.wheel_right_cmd_radps, m.wheel_left_meas_radps, m.wheel_right_meas_radps,
            m.frames_left, m.frames_right) == (3, 0.5, -0.25, 3.1, 3.3, 3.0, 3.2, 1, 1)
    assert s.decode_motion(data) == s.MotionRecord(T_NS, 3, 0.5, -0.25, 3.1, 3.3, 3.0, 3.2,
                                                   1, 1)


def test_transition_and_string() -> None:
    m = _decode(s.TRANSITION, s.encode_transition(T_NS, "READY", "FAULT", "sensor fsr2 NaN",
                                                  "SENSOR_NAN", 5, "fsr2", "reads NaN"))
    assert (m.src, m.dst, m.reason, m.fault_kind, m.fault_code, m.fault_subject,
            m.fault_detail) == ("READY", "FAULT", "sensor fsr2 NaN", "SENSOR_NAN", 5, "fsr2",
                                "reads NaN")
    assert _decode(s.STRING, s.encode_string("prompt: lean forward")).data == (
        "prompt: lean forward")


def test_odometry() -> None:
    m = _decode(s.ODOMETRY, s.encode_odometry(T_NS, 1.0, -2.0, math.pi / 2, 0.8, 0.3))
    assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link")
    assert (m.pose.pose.position.x, m.pose.pose.position.y) == (1.0, -2.0)
    assert m.pose.pose.orientation.w == pytest.approx(math.cos(math.pi / 4))
    assert (m.twist.twist.linear.x, m.twist.twist.angular.z) == (0.8, 0.3)
    assert len(m.pose.covariance) == 36


def test_every_topic_has_a_definition() -> None:
    assert set(s.TOPIC_TYPES.values()) <= set(s.MSGDEFS)


def test_decoders_refuse_foreign_bytes() -> None:
    with pytest.raises(ValueError, match="CDR"):
        s.decode_motion(b"\x00\x00\x00\x00" + bytes(80))
    with pytest.raises(ValueError, match="CDR"):
        s.decode_adc(b"xx")


def test_intent_refs() -> None:
    data = s.encode_intent(T_NS, 1.0, 2.0, 0.75, -0.125, 0, 0, False, True, False, False)
    assert s.decode_intent_refs(data) == (0.75, -0.125)
