"""The controller's status frame: DBC, value tables, byte-exact codec, id clashes,
bus-load budget, and the frames a running controller sends."""

from __future__ import annotations

import itertools
from pathlib import Path

import can
import pytest
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

from firmware_bridge.can import status as sf
from firmware_bridge.can.busload import drive_traffic, frame_bits, load_fraction
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.states import ControllerState
from hil.record.can_stats import frame_bits as stats_frame_bits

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


@pytest.mark.parametrize(("period_ns", "gap_ns", "ok"), [
    (20_000_000, 40_000_000, True), (40_000_000, 40_000_000, True),
    (40_000_000, 20_000_000, True), (20_000_000, 20_000_000, False),
    (20_000_000, 30_000_000, False), (10_000_000, 40_000_000, False),
    (4_000_000, 40_000_000, False)])
def test_the_bus_load_budget_limits_the_status_period_and_event_gap(
        tmp_path: Path, period_ns: int, gap_ns: int, ok: bool) -> None:
    p = _vehicle_file(tmp_path, status__period_ns=period_ns, status__event_min_gap_ns=gap_ns)
    drives = load_fraction(drive_traffic(VEHICLE), 500_000)
    # periodic frames plus event frames at their worst-case rate (one per gap)
    with_status = drives + (1e9 / period_ns + 1e9 / gap_ns) * frame_bits(8) / 500_000
    assert (with_status <= 0.35) == ok  # the second specification of the budget
    if ok:
        assert load_vehicle(p).status.period_ns == period_ns
    else:
        with pytest.raises(ConfigError, match=r"status.period_ns: .*bus load"):
            load_vehicle(p)


def test_a_period_that_is_not_whole_motion_ticks_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="whole number of motion periods"):
        load_vehicle(_vehicle_file(tmp_path, status__period_ns=21_000_001))
    with pytest.raises(ConfigError, match="status.event_min_gap_ns: must be a whole number"):
        load_vehicle(_vehicle_file(tmp_path, status__event_min_gap_ns=40_000_001))


def test_the_shipped_vehicles_fit_the_budget_with_event_frames() -> None:
    for name in ("qolo", "qolo_matrix", "qolo_row8"):
        v = load_vehicle(name)
        load = load_fraction([*drive_traffic(v), *sf.status_traffic(v)], v.can.bitrate)
        assert load <= v.status.bus_load_max, name
        assert [f.frames_per_s for f in sf.status_traffic(v)] == [
            1e9 / v.status.period_ns, 1e9 / v.status.event_min_gap_ns]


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


def _run_publisher(pub: sf.StatusPublisher, changes: dict[int, tuple]) -> list[tuple]:
    """Tick ``pub`` 60 times (2 ms apart); ``changes[k]`` = (state, cause, gate) from
    tick k on; the (tick, state, cause, gate) of every frame sent."""
    sent: list[tuple] = []
    ctl = _Ctl()
    k_now = [0]

    def log(m: can.Message) -> None:
        d = sf.decode_status(m.data)
        sent.append((k_now[0], d.state, d.fault_cause, d.backward_gate))

    pub._log = log
    for k in range(60):
        k_now[0] = k
        if k in changes:
            state, cause, gate = changes[k]
            ctl.state, ctl.fault_cause, ctl.gate_open = state, cause, gate
        pub.tick(ctl, k * 2_000_000)
    return sent


def test_a_change_is_sent_at_once_and_event_frames_keep_their_gap() -> None:
    S = ControllerState
    nan = FaultCause(FaultKind.SENSOR_NAN, "fsr3")
    with can.Bus(interface="virtual", channel="status-ev") as tx:
        pub = sf.StatusPublisher(tx, 10, event_gap_ticks=20)
        sent = _run_publisher(pub, {3: (S.READY, None, False), 7: (S.READY, None, True),
                                    33: (S.FAULT, nan, True), 35: (S.ESTOP, nan, True),
                                    58: (S.ESTOP, nan, False)})
    F, E = int(S.FAULT), int(S.ESTOP)
    k_sn = int(FaultKind.SENSOR_NAN)
    assert sent == [
        (0, 3, 0, False),
        (3, 2, 0, False),       # READY: an event frame at once
        (10, 2, 0, True),       # the gate at 7 is inside the gap: the periodic frame has it
        (20, 2, 0, True),
        (30, 2, 0, True),
        (33, F, k_sn, True),    # FAULT: at once (the last event frame was at 3)
        (40, E, k_sn, True),    # ESTOP at 35 inside the gap: carried by the periodic frame
        (50, E, k_sn, True),
        (58, E, k_sn, False),   # gate closes, the gap since 33 has passed: at once
    ]
    assert (pub.tx_frames, pub.tx_events) == (9, 3)


def test_a_pending_change_goes_out_when_the_gap_has_passed() -> None:
    S = ControllerState
    with can.Bus(interface="virtual", channel="status-ev2") as tx:
        pub = sf.StatusPublisher(tx, 50, event_gap_ticks=5)
        sent = _run_publisher(pub, {1: (S.READY, None, False), 2: (S.READY, None, True)})
    assert [s[0] for s in sent] == [0, 1, 6, 50]   # the gate at 2 waits for tick 1 + 5
    assert sent[2][3] is True and pub.tx_events == 2


def test_without_an_event_gap_only_periodic_frames_are_sent() -> None:
    with can.Bus(interface="virtual", channel="status-ev3") as tx:
        pub = sf.StatusPublisher(tx, 10)
        sent = _run_publisher(pub, {3: (ControllerState.READY, None, False)})
    assert [s[0] for s in sent] == [0, 10, 20, 30, 40, 50] and pub.tx_events == 0


@given(st.lists(st.tuples(st.integers(0, 199), st.sampled_from(list(ControllerState)),
                          st.booleans()), max_size=30),
       st.integers(1, 20), st.integers(1, 30))
@example([(10, ControllerState.WAIT_NEUTRAL, False), (11, ControllerState.BOOT, False),
          (12, ControllerState.WAIT_NEUTRAL, False)], 8, 2)   # back to the value last sent
@settings(max_examples=150, deadline=None)
def test_event_frames_never_exceed_their_rate_and_no_change_is_lost(
        changes: list, period: int, gap: int) -> None:
    """Safety of the observation: any two event frames at least ``gap`` ticks apart
    (the bus-load figure's worst case), and every tick's state reaches the bus within
    ``min(gap, period)`` ticks unless a later change replaced it."""
    sent: list[tuple[int, tuple]] = []
    ctl = _Ctl()
    pub = sf.StatusPublisher(_Sink(sent), period, event_gap_ticks=gap)  # type: ignore[arg-type]
    table = {k: (s, g) for k, s, g in changes}
    truth = []
    for k in range(200):
        if k in table:
            ctl.state, ctl.gate_open = table[k]
        truth.append((int(ctl.state), bool(ctl.gate_open)))
        _Sink.k = k
        pub.tick(ctl, k * 2_000_000)
    ticks = [k for k, _ in sent]
    events = [k for k in ticks if k % period]
    assert all(b - a >= gap for a, b in itertools.pairwise(events))
    assert pub.tx_events == len(events)
    bound = min(gap, period)
    for k in range(200 - bound):
        if k and truth[k] != truth[k - 1]:
            # the new value is on the bus by k + bound, or replaced before it got there; a
            # value back to the one last sent needs no frame (found by hypothesis: BOOT for
            # one tick between two WAIT_NEUTRALs, the frame of the first still the newest)
            later = [v for t, v in sent if k <= t <= k + bound]
            newest = [v for t, v in sent if t <= k + bound][-1:]
            replaced = any(truth[j] != truth[k] for j in range(k, k + bound + 1))
            assert truth[k] in later or newest == [truth[k]] or replaced


class _Sink:
    k = 0

    def __init__(self, out: list) -> None:
        self.out = out

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        d = sf.decode_status(msg.data)
        self.out.append((_Sink.k, (d.state, d.backward_gate)))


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
    from hil.dut.rig import Rig
    from hil.run.runner import drive_actions, prepare_inputs
    from hil.scenario.load import load_scenario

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

    c.status = pub = sf.StatusPublisher(rig.bus, sf.status_period_ticks(vehicle), log=log,
                                        event_gap_ticks=sf.status_event_gap_ticks(vehicle))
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
    periodic = scn.duration_s * 1e9 // vehicle.status.period_ns
    assert len(got) == len(expected) == periodic + pub.tx_events
    assert pub.tx_events >= 3   # READY, DRIVING, the gate: each sent as it happened
    seen = {d["State"] for d in got}
    assert {int(ControllerState.READY), int(ControllerState.DRIVING)} <= seen
    assert any(d["BackwardGate"] for d in got)         # the scenario opens the gate
    for d, (state, cause, gate, active, v, w) in zip(got, expected, strict=True):
        assert (d["State"], d["FaultCause"], bool(d["BackwardGate"]),
                bool(d["IntentActive"])) == (state, cause, gate, active)
        assert d["VCmd"] == pytest.approx(v, abs=0.0005)
        assert d["OmegaCmd"] == pytest.approx(w, abs=0.0005)
