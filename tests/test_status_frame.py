"""The controller's status frame: DBC, value tables, byte-exact codec, id clashes,
bus-load budget, and the frames a running controller sends."""

from __future__ import annotations

from pathlib import Path

import can
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.can import status as sf
from firmware_bridge.can.busload import drive_traffic, frame_bits, load_fraction
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.states import ControllerState
from hil.can_stats import frame_bits as stats_frame_bits

DB = sf.load_status_dbc()
MSG = DB.get_message_by_name("Qolo_Status")
VEHICLE = load_vehicle("qolo")


def test_dbc_value_tables_equal_the_enums() -> None:
    sig = MSG.get_signal_by_name("FaultCause")
    assert {int(k): str(v) for k, v in sig.choices.items()} == {int(k): k.name for k in FaultKind}
    sig = MSG.get_signal_by_name("State")
    assert {int(k): str(v) for k, v in sig.choices.items()} == {
        int(s): s.name for s in ControllerState}


def test_dbc_message_matches_the_module() -> None:
    assert MSG.frame_id == sf.STATUS_FRAME_ID and MSG.length == sf.STATUS_DLC
    assert not MSG.is_extended_frame and MSG.senders == ["Qolo_Controller"]
    assert sf.CONTROLLER_FRAME_IDS == {m.frame_id for m in DB.messages}
    v = MSG.get_signal_by_name("VCmd")
    assert (v.scale, v.is_signed, v.length) == (sf.V_SCALE, True, 12)
    assert MSG.get_signal_by_name("Cop").scale == sf.COP_SCALE
    assert MSG.get_signal_by_name("Pressure").scale == sf.P_SCALE


STATUS = st.builds(
    sf.ControllerStatus,
    state=st.sampled_from([int(s) for s in ControllerState]),
    fault_cause=st.sampled_from([int(k) for k in FaultKind]),
    backward_gate=st.booleans(), intent_active=st.booleans(),
    alive_counter=st.integers(0, 3),
    v_cmd_mps=st.integers(-2048, 2047).map(lambda r: r * 0.001),
    omega_cmd_radps=st.integers(-2048, 2047).map(lambda r: r * 0.001),
    cop=st.integers(-512, 511).map(lambda r: r * 0.002),
    pressure=st.integers(0, (1 << 14) - 1).map(lambda r: r * 0.5))


def _as_signals(s: sf.ControllerStatus) -> dict[str, float | int]:
    return {"State": s.state, "FaultCause": s.fault_cause, "BackwardGate": int(s.backward_gate),
            "IntentActive": int(s.intent_active), "AliveCounter": s.alive_counter,
            "VCmd": s.v_cmd_mps, "OmegaCmd": s.omega_cmd_radps, "Cop": s.cop,
            "Pressure": s.pressure}


@settings(max_examples=400, deadline=None)
@given(STATUS)
def test_encoder_is_byte_identical_to_cantools_and_round_trips(s: sf.ControllerStatus) -> None:
    data = sf.encode_status(s)
    assert data == MSG.encode(_as_signals(s), strict=True)
    back = sf.decode_status(data)
    dec = MSG.decode(data, decode_choices=False)
    assert back.state == dec["State"] == s.state
    assert back.fault_cause == dec["FaultCause"] == s.fault_cause
    for mine, theirs, given_ in ((back.v_cmd_mps, dec["VCmd"], s.v_cmd_mps),
                                 (back.omega_cmd_radps, dec["OmegaCmd"], s.omega_cmd_radps),
                                 (back.cop, dec["Cop"], s.cop),
                                 (back.pressure, dec["Pressure"], s.pressure)):
        assert mine == pytest.approx(theirs, abs=1e-12) and mine == pytest.approx(given_)
    assert (back.backward_gate, back.intent_active, back.alive_counter) == (
        s.backward_gate, s.intent_active, s.alive_counter)


@settings(max_examples=200, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3), st.floats(-10, 1e5))
def test_values_outside_the_ranges_are_clamped_never_wrapped(
        v: float, w: float, cop: float, p: float) -> None:
    s = sf.ControllerStatus(2, 0, False, True, 1, v, w, cop, p)
    back = sf.decode_status(sf.encode_status(s))
    assert back.v_cmd_mps == pytest.approx(min(max(v, -2.048), 2.047), abs=0.0006)
    assert back.omega_cmd_radps == pytest.approx(min(max(w, -2.048), 2.047), abs=0.0006)
    assert back.cop == pytest.approx(min(max(cop, -1.024), 1.022), abs=0.0011)
    assert back.pressure == pytest.approx(min(max(p, 0.0), 8191.5), abs=0.26)


def test_decode_refuses_a_wrong_length() -> None:
    with pytest.raises(ValueError, match="8 bytes"):
        sf.decode_status(b"\x00" * 7)


@pytest.mark.parametrize("kind", list(FaultKind))
def test_typed_causes_give_their_kind(kind: FaultKind) -> None:
    assert sf.fault_kind_of(FaultCause(kind, "left")) is kind
    assert sf.fault_kind_of(None) is FaultKind.NONE


def _vehicle_file(tmp_path: Path, **changes: object) -> Path:
    data = yaml.safe_load(Path("firmware_bridge/vehicles/qolo.yaml").read_text())
    for dotted, value in changes.items():
        node = data
        *head, last = dotted.split("__")
        for k in head:
            node = node[k]
        node[last] = value
    data["nominal_profile"] = str(Path("firmware_bridge/vehicles/qolo_nominal.yaml").resolve())
    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_a_drive_on_the_status_frames_node_is_refused_at_load(tmp_path: Path) -> None:
    p = _vehicle_file(tmp_path, drive__node_ids={"left": 0, "right": 63})
    with pytest.raises(ConfigError) as err:
        load_vehicle(p)
    text = str(err.value)
    assert "drive.node_ids.right" in text and "0x7E0" in text and str(p) in text


@pytest.mark.parametrize(("period_ns", "ok"), [(20_000_000, True), (40_000_000, True),
                                               (10_000_000, False), (4_000_000, False)])
def test_the_bus_load_budget_limits_the_status_period(
        tmp_path: Path, period_ns: int, ok: bool) -> None:
    p = _vehicle_file(tmp_path, status__period_ns=period_ns)
    drives = load_fraction(drive_traffic(VEHICLE), 500_000)
    with_status = drives + 1e9 / period_ns * frame_bits(8) / 500_000
    assert (with_status <= 0.35) == ok  # the second specification of the budget
    if ok:
        assert load_vehicle(p).status.period_ns == period_ns
    else:
        with pytest.raises(ConfigError, match=r"status.period_ns: .*bus load"):
            load_vehicle(p)


def test_a_period_that_is_not_whole_motion_ticks_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="whole number of motion periods"):
        load_vehicle(_vehicle_file(tmp_path, status__period_ns=21_000_001))


def test_frame_bits_has_one_home() -> None:
    assert stats_frame_bits is frame_bits
    assert frame_bits(8) == 135 and frame_bits(8, stuffing=False) == 111


class _Ctl:
    """What the publisher reads of a controller."""

    def __init__(self) -> None:
        from firmware_bridge.intent import Intent
        from firmware_bridge.safety.limits import LimitedCommand

        self.state = ControllerState.DRIVING
        self.fault_cause: str | None = None
        self.gate_open = False
        self.intent = Intent(0.5, 0.1, 0.25, 1500.0, True)
        self.cmd = LimitedCommand(0.4, 0.1, 1.0, 2.0, 1.0)


def test_the_publisher_sends_every_period_ticks_and_decodes_with_cantools() -> None:
    with can.Bus(interface="virtual", channel="status-pub") as tx, \
            can.Bus(interface="virtual", channel="status-pub") as rx:
        logged: list[can.Message] = []
        pub = sf.StatusPublisher(tx, 10, log=logged.append)
        ctl = _Ctl()
        for k in range(25):
            if k == 15:
                ctl.state, ctl.fault_cause = (ControllerState.FAULT,
                                                   FaultCause(FaultKind.SENSOR_NAN, "fsr3"))
            pub.tick(ctl, k * 2_000_000)
        frames = [m for m in iter(lambda: rx.recv(0.05), None)]
        assert [m.arbitration_id for m in frames] == [0x7E0] * 3 and pub.tx_frames == 3
        assert [m.timestamp for m in logged] == [0.0, 0.02, 0.04]
        dec = [DB.decode_message(m.arbitration_id, m.data) for m in frames]
        assert [str(d["State"]) for d in dec] == ["DRIVING", "DRIVING", "FAULT"]
        assert [str(d["FaultCause"]) for d in dec] == ["NONE", "NONE", "SENSOR_NAN"]
        assert [d["AliveCounter"] for d in dec] == [0, 1, 2]
        assert dec[0]["VCmd"] == pytest.approx(0.4) and dec[0]["Cop"] == pytest.approx(0.25)


def test_a_failed_status_send_is_counted_never_raised() -> None:
    class Dead:
        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            raise can.CanOperationError("transceiver off")

    pub = sf.StatusPublisher(Dead(), 1)  # type: ignore[arg-type]
    pub.tick(_Ctl(), 0)
    assert (pub.tx_frames, pub.tx_errors) == (0, 1)


def test_status_frames_over_a_scenario_match_the_controller_state() -> None:
    """A scenario in the in-process rig with the controller's status publisher on its
    bus: every status frame, decoded with cantools from the repository's DBC, equals
    the controller's state, gate, intent and command at the tick it was sent."""
    from firmware_bridge.can.bus import open_bus
    from firmware_bridge.clock import SimClock
    from firmware_bridge.scheduler import Scheduler
    from hil.rig import Rig
    from hil.runner import drive_actions, prepare_inputs
    from hil.scenario import load_scenario

    scn = load_scenario(Path("scenarios/backward/one_thumb.yaml"))
    vehicle = scn.resolved.vehicle
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        profile, adc, rng = prepare_inputs(scn, vehicle, Path(tmp), scn.seed)
    sched = Scheduler(SimClock())
    rig = Rig(vehicle, profile, adc, sched, sim_params=scn.drives, rng=rng, frame_stats=False)
    spy = open_bus(rig.can_cfg)
    expected: list[tuple[int, int, bool, bool, float, float]] = []
    c = rig.controller

    def log(frame: can.Message) -> None:   # what the controller was when it sent it
        expected.append((int(c.state), int(sf.fault_kind_of(c.fault_cause)), c.gate_open,
                         c.intent.active, c.cmd.v_mps, c.cmd.omega_radps))

    c.status = sf.StatusPublisher(rig.bus, sf.status_period_ticks(vehicle), log=log)
    rig.add_actions(drive_actions(rig, scn))
    rig.add_tasks()
    got = []
    try:
        end = round(scn.duration_s * 1e9)
        step = 100_000_000
        for t in range(step, end + step, step):
            sched.run(min(t, end))
            msg = spy.recv(0.0)
            while msg is not None:
                if msg.arbitration_id == sf.STATUS_FRAME_ID:
                    got.append(DB.decode_message(msg.arbitration_id, msg.data,
                                                 decode_choices=False))
                msg = spy.recv(0.0)
    finally:
        rig.shutdown(sched.clock.now_ns())
        spy.shutdown()
    assert len(got) == len(expected) == scn.duration_s * 1e9 // vehicle.status.period_ns
    seen = {d["State"] for d in got}
    assert {int(ControllerState.READY), int(ControllerState.DRIVING)} <= seen
    assert any(d["BackwardGate"] for d in got)         # the scenario opens the gate
    for d, (state, cause, gate, active, v, w) in zip(got, expected, strict=True):
        assert (d["State"], d["FaultCause"], bool(d["BackwardGate"]),
                bool(d["IntentActive"])) == (state, cause, gate, active)
        assert d["VCmd"] == pytest.approx(v, abs=0.0005)
        assert d["OmegaCmd"] == pytest.approx(w, abs=0.0005)
