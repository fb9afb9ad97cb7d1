"""The struct codec of odrive_codec.py against the repo's DBC (cantools), over
random values; round trips; exact bytes of hand-written frames."""

from __future__ import annotations

import math
import struct
from typing import Any

import cantools
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.can.odrive.dbc import DBC_PATH, dbc_for_nodes, load_dbc, write_dbc_for_nodes

DB: Any = load_dbc()
NODES = st.sampled_from([0, 1])
U32 = st.integers(0, 2**32 - 1)
U8 = st.integers(0, 255)
F32 = st.floats(width=32, allow_nan=False, allow_infinity=False)

# (codec dataclass, DBC command name, {field: DBC signal})  -- the second specification
FRAMES = {
    oc.Heartbeat: ("Heartbeat", {"axis_error": "Axis_Error", "axis_state": "Axis_State",
                                 "procedure_result": "Procedure_Result",
                                 "trajectory_done": "Trajectory_Done_Flag"}),
    oc.Estop: ("Estop", {}),
    oc.SetAxisState: ("Set_Axis_State", {"requested_state": "Axis_Requested_State"}),
    oc.EncoderEstimates: ("Get_Encoder_Estimates", {"pos_turns": "Pos_Estimate",
                                                    "vel_turns_s": "Vel_Estimate"}),
    oc.SetControllerMode: ("Set_Controller_Mode", {"control_mode": "Control_Mode",
                                                   "input_mode": "Input_Mode"}),
    oc.SetInputVel: ("Set_Input_Vel", {"vel_turns_s": "Input_Vel",
                                       "torque_ff_nm": "Input_Torque_FF"}),
    oc.ClearErrors: ("Clear_Errors", {"identify": "Identify"}),
}

MESSAGES = st.one_of(
    st.builds(oc.Heartbeat, U32, U8, U8, U8),
    st.just(oc.Estop()),
    st.builds(oc.SetAxisState, U32),
    st.builds(oc.EncoderEstimates, F32, F32),
    st.builds(oc.SetControllerMode, U32, U32),
    st.builds(oc.SetInputVel, F32, F32),
    st.builds(oc.ClearErrors, U8),
)


def _dbc_message(node_id: int, msg: oc.OdriveMessage) -> Any:
    return DB.get_message_by_name(f"Axis{node_id}_{FRAMES[type(msg)][0]}")


def _signals(msg: oc.OdriveMessage) -> dict[str, float]:
    return {sig: getattr(msg, f) for f, sig in FRAMES[type(msg)][1].items()}


def test_dbc_describes_exactly_the_codec_frames() -> None:
    assert {m.frame_id for m in DB.messages} == {
        oc.arbitration_id(n, c) for n in (0, 1) for c in oc.DLC}
    for node in (0, 1):
        for cls, (name, fields) in FRAMES.items():
            m = DB.get_message_by_name(f"Axis{node}_{name}")
            cmd = oc.CMD_OF[cls]
            assert m.frame_id == oc.arbitration_id(node, cmd)
            assert m.length == oc.DLC[cmd] and not m.is_extended_frame
            assert sorted(s.name for s in m.signals) == sorted(fields.values())
    hb: Any = DB.get_message_by_name("Axis0_Heartbeat").get_signal_by_name("Axis_State")
    assert {int(k): str(v) for k, v in hb.choices.items()} == {
        s.value: s.name for s in oc.AxisState}
    mode: Any = DB.get_message_by_name("Axis1_Set_Controller_Mode")
    assert {int(k): str(v) for k, v in mode.get_signal_by_name("Control_Mode").choices.items()} \
        == {s.value: s.name for s in oc.ControlMode}
    assert {int(k): str(v) for k, v in mode.get_signal_by_name("Input_Mode").choices.items()} \
        == {s.value: s.name for s in oc.InputMode}


@given(NODES, MESSAGES)
def test_codec_bytes_equal_cantools_encode(node_id: int, msg: oc.OdriveMessage) -> None:
    cmd, payload = oc.encode(msg)
    m = _dbc_message(node_id, msg)
    assert m.frame_id == oc.arbitration_id(node_id, cmd)
    assert payload == m.encode(_signals(msg), scaling=False, strict=True)


@given(NODES, MESSAGES)
def test_round_trips_codec_and_cantools(node_id: int, msg: oc.OdriveMessage) -> None:
    cmd, payload = oc.encode(msg)
    assert oc.decode(cmd, payload) == msg
    decoded = _dbc_message(node_id, msg).decode(payload, decode_choices=False, scaling=False)
    assert decoded == pytest.approx(_signals(msg), nan_ok=False)
    assert oc.split_id(oc.arbitration_id(node_id, cmd)) == (node_id, cmd)


@given(st.binary(min_size=8, max_size=8), NODES)
def test_decode_of_any_payload_matches_cantools(data: bytes, node_id: int) -> None:
    for cls in (oc.SetInputVel, oc.EncoderEstimates, oc.Heartbeat, oc.SetControllerMode):
        cmd = oc.CMD_OF[cls]
        ours = oc.decode(cmd, data)
        theirs: Any = DB.get_message_by_frame_id(oc.arbitration_id(node_id, cmd)).decode(
            data, decode_choices=False, scaling=False)
        for f, sig in FRAMES[cls][1].items():
            a, b = getattr(ours, f), theirs[sig]
            assert a == b or (math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize(("msg", "cmd", "hexdata"), [
    (oc.SetInputVel(1.0, 0.0), 0x00D, "0000803f00000000"),
    (oc.SetInputVel(-2.5, 0.5), 0x00D, "000020c00000003f"),
    (oc.Heartbeat(axis_error=0x01000000, axis_state=8), 0x001, "0000000108000000"),
    (oc.SetAxisState(8), 0x007, "08000000"),
    (oc.SetControllerMode(2, 1), 0x00B, "0200000001000000"),
    (oc.ClearErrors(), 0x018, "00"),
    (oc.Estop(), 0x002, ""),
    (oc.EncoderEstimates(10.0, -1.0), 0x009, "00002041000080bf"),
])
def test_exact_bytes(msg: oc.OdriveMessage, cmd: int, hexdata: str) -> None:
    assert oc.encode(msg) == (cmd, bytes.fromhex(hexdata))
    assert oc.decode(cmd, bytes.fromhex(hexdata)) == msg


def test_exact_arbitration_ids() -> None:
    assert oc.arbitration_id(1, oc.CMD_SET_INPUT_VEL) == 0x02D
    assert oc.arbitration_id(0, oc.CMD_HEARTBEAT) == 0x001
    assert oc.arbitration_id(63, oc.CMD_CLEAR_ERRORS) == 0x7F8
    assert struct.pack("<f", 1.0) == bytes.fromhex("0000803f")


def test_decode_refuses_bad_frames() -> None:
    with pytest.raises(oc.FrameError, match="unknown"):
        oc.decode(0x1F, b"")
    with pytest.raises(oc.FrameError, match="expected 8 bytes, got 7"):
        oc.decode(oc.CMD_SET_INPUT_VEL, bytes(7))


def test_dbc_for_nodes_matches_file_and_other_ids(tmp_path) -> None:
    generated = dbc_for_nodes([0, 1])
    for m in DB.messages:
        g = generated.get_message_by_frame_id(m.frame_id)
        assert g.name == m.name and g.length == m.length
        values = {s.name: 1 for s in m.signals}
        assert g.encode(values) == m.encode(values)
    path = write_dbc_for_nodes([5, 9], tmp_path / "nodes.dbc")
    other: Any = cantools.database.load_file(str(path))
    msg = other.get_message_by_name("Axis9_Set_Input_Vel")
    assert msg.frame_id == 9 << 5 | 0x00D
    assert msg.encode({"Input_Vel": 1.0, "Input_Torque_FF": 0.0}) == oc.pack_set_input_vel(1.0)
    with pytest.raises(ValueError):
        dbc_for_nodes([64])
    assert DBC_PATH.is_file()


@given(U32, U8, U8, U8)
def test_heartbeat_hot_path_matches_cantools(err: int, state: int, result: int, done: int) -> None:
    m = DB.get_message_by_name("Axis0_Heartbeat")
    data = oc.pack_heartbeat(err, state, result, done)
    assert data == m.encode({"Axis_Error": err, "Axis_State": state,
                             "Procedure_Result": result, "Trajectory_Done_Flag": done})
    assert oc.unpack_heartbeat(data) == (err, state, result, done)
    assert data == oc.encode(oc.Heartbeat(err, state, result, done))[1]
