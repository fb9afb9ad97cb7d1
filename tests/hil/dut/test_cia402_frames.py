"""The bus observer reads CiA 402 drives: the controller's RPDO1 target velocities and
the drives' TPDO1 velocity actual values, as the real CiA 402 protocol and the real
CiA 402 drive simulator put them on the bus, back in wheel rad/s."""

from __future__ import annotations

import math
import uuid
from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_bridge.can import make_drive_protocol
from firmware_bridge.config import load_vehicle
from hil.checks.base import CheckContext
from hil.checks.rules.motion import AccelRule, SpeedRule
from hil.dut.bus_observer import BusObserver, drive_traffic, observer_unsupported
from hil.dut.drive_frames import drive_frames, traffic_unsupported
from tests.support.observed_rig import observed_run

REPO = Path(__file__).resolve().parents[3]
CIA = load_vehicle("qolo_cia402")
#: CiA 402 (restated, a second specification): RPDO1 is 200h + node, TPDO1 180h + node
RPDO1, TPDO1 = 0x200, 0x180
#: the shipped vehicle: rpm at the motor, gear 12.64, so one rpm is this much at the wheel
RPM_AT_WHEEL_RADPS = 2 * math.pi / 60 / 12.64


@pytest.fixture
def virtual_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """Two ends of one python-can ``virtual`` channel: the controller's and the bench's."""
    channel = f"cia402-observer-{uuid.uuid4().hex}"
    tx = can.Bus(interface="virtual", channel=channel)
    rx = can.Bus(interface="virtual", channel=channel)
    try:
        yield tx, rx
    finally:
        tx.shutdown()
        rx.shutdown()


def _received(rx: can.BusABC) -> list[can.Message]:
    """What the bench's end got, stamped as one tick (the virtual bus stamps the wall
    clock, which a loaded machine may spread over more than the observer's tick gap)."""
    out = []
    while (m := rx.recv(timeout=0.0)) is not None:
        m.timestamp = 0.0
        out.append(m)
    return out


def test_cia402_is_observed_and_odrive_still_is() -> None:
    assert observer_unsupported(CIA) is None
    assert observer_unsupported(load_vehicle("qolo")) is None
    assert traffic_unsupported(load_vehicle("qolo")) is None
    assert traffic_unsupported(CIA) is None   # hil bench --dut process reads both


@pytest.mark.parametrize(("left", "right"), [(0.0, 0.0), (3.0, -2.5), (-7.25, 9.9),
                                              (1e-3, -1e-3)])
def test_rpdo1_of_the_real_protocol_decodes_to_the_wheel_setpoints(
        virtual_pair: tuple[can.BusABC, can.BusABC], left: float, right: float) -> None:
    tx, rx = virtual_pair
    proto = make_drive_protocol(CIA, tx)
    for frame in proto.make_command(left, right):
        tx.send(frame)
    got = _received(rx)
    assert [m.arbitration_id for m in got] == [RPDO1 + CIA.drive.node_ids.left,
                                                RPDO1 + CIA.drive.node_ids.right]
    dec = drive_frames(CIA)
    cmds = [dec.command_radps(dec.command_ids[m.arbitration_id], m.data) for m in got]
    # integer rpm on the wire: within half an rpm of the setpoint
    assert cmds[0] == pytest.approx(left, abs=RPM_AT_WHEEL_RADPS / 2 + 1e-12)
    assert cmds[1] == pytest.approx(right, abs=RPM_AT_WHEEL_RADPS / 2 + 1e-12)
    obs = BusObserver(CIA)
    for m in got:
        obs.on_frame(m)
    (tick,) = obs.finish()
    assert (tick.frames_left, tick.frames_right) == (1, 1)
    assert (tick.left_radps, tick.right_radps) == (cmds[0], cmds[1])
    v_err, w_err, wheel_err = dec.command_error()
    assert wheel_err == pytest.approx(RPM_AT_WHEEL_RADPS / 2)
    assert abs(tick.v_cmd_mps - CIA.geometry.wheel_radius_m * (left + right) / 2) <= v_err + 1e-12
    assert abs(tick.omega_cmd_radps - CIA.geometry.wheel_radius_m * (right - left)
               / CIA.geometry.track_m) <= w_err + 1e-12


def test_stop_frames_are_zero_commands_and_bad_lengths_are_ignored(
        virtual_pair: tuple[can.BusABC, can.BusABC]) -> None:
    tx, rx = virtual_pair
    proto = make_drive_protocol(CIA, tx)
    for frame in [*proto.make_stop(), *proto.make_estop()]:
        tx.send(frame)
    frames = _received(rx)
    dec = drive_frames(CIA)
    assert [dec.command_radps(dec.command_ids[m.arbitration_id], m.data) for m in frames] == [
        0.0] * 4
    node = CIA.drive.node_ids.left
    short = can.Message(arbitration_id=RPDO1 + node, is_extended_id=False, data=b"\x0f\x00")
    bad_fb = can.Message(arbitration_id=TPDO1 + node, is_extended_id=False, data=b"\x27")
    obs = BusObserver(CIA)
    for m in (short, bad_fb):
        obs.on_frame(m)
    assert obs.finish() == [] and obs.ignored == 2


def test_the_command_error_is_half_an_rpm_and_widens_accel_only_by_twice_it() -> None:
    v_err, w_err, wheel_err = drive_frames(CIA).command_error()
    r, track = CIA.geometry.wheel_radius_m, CIA.geometry.track_m
    assert v_err == pytest.approx(r * RPM_AT_WHEEL_RADPS / 2)
    assert w_err == pytest.approx(r * RPM_AT_WHEEL_RADPS / track)
    assert drive_frames(load_vehicle("qolo")).command_error() == (0.0, 0.0, 0.0)
    a, dt = CIA.limits.a_max_mps2, 0.002
    t = np.array([0.0, dt])
    for err, step, verdict in ((0.0, a * dt + 1e-4, "fail"), (v_err, a * dt + 1e-4, "pass"),
                               (v_err, a * dt + 2 * v_err + 1e-4, "fail")):
        ctx = CheckContext.from_vehicle(CIA, cmd_error=(err, w_err, wheel_err))
        rule = AccelRule(ctx)
        rule.feed({"t_s": t, "state": np.zeros(2), "fault_latched": np.zeros(2),
                   "v_cmd_mps": np.array([0.0, step]), "omega_cmd_radps": np.zeros(2)})
        assert rule.results([])[0].verdict == verdict, (err, step)


def test_the_command_error_lets_speed_exceed_a_limit_by_the_rounding_only() -> None:
    v_err, w_err, wheel_err = drive_frames(CIA).command_error()
    back = CIA.limits.v_back_max_mps
    t = np.array([0.0, 0.002])
    for err, v, verdict in ((0.0, back + v_err / 2, "fail"), (v_err, back + v_err / 2, "pass"),
                            (v_err, back + 2 * v_err, "fail")):
        rule = SpeedRule(CheckContext.from_vehicle(CIA, cmd_error=(err, w_err, wheel_err)))
        rule.feed({"t_s": t, "v_cmd_mps": np.array([0.0, -v]), "omega_cmd_radps": np.zeros(2),
                   "wheel_left_cmd_radps": np.zeros(2), "wheel_right_cmd_radps": np.zeros(2)})
        got = {r.name: r.verdict for r in rule.results([])}
        assert got["speed.v_back_max"] == verdict, (err, v)


def test_bench_traffic_of_the_real_cia402_link_reads_its_start_up_and_stop() -> None:
    """The real CiA 402 controller and simulator in the rig, the run ended by the rig's
    stop: each drive was asked to enable operation, reported Operation enabled in its
    statusword, and got target 0 with quick stop last (hil bench --dut process's eyes)."""
    from hil.dut.drive_frames import RUN, RUNNING, STOP, VEL
    from hil.run.bench_process import startup_checks, stop_sequence

    run = observed_run(REPO / "scenarios" / "cia402" / "postures" / "forward.yaml")
    traffic = drive_traffic(run.frames, CIA, 0.0)
    assert [tr.node_id for tr in traffic.values()] == [CIA.drive.node_ids.left,
                                                        CIA.drive.node_ids.right]
    for check in startup_checks(traffic):
        assert check.verdict == "pass", check
    for tr in traffic.values():
        assert tr.heartbeats and tr.encoders and len(tr.reports) == len(tr.encoders)
        asked = next(t for t, what, _ in tr.commands if what == RUN)
        assert next(t for t, st in tr.reports if st == RUNNING) >= asked
        assert max(abs(v) for _, what, v in tr.commands if what == VEL) > 0   # it drove
        ok, _, detail = stop_sequence(tr)
        assert ok, detail
        assert [(w, int(c)) for t, w, c in tr.commands if w == STOP] == [(STOP, 0x0002)]


def test_observed_ticks_and_feedback_equal_the_in_process_rig() -> None:
    """The real CiA 402 controller and simulator in the rig: every tick the bench sees on
    the bus carries the controller's wheel commands to half an rpm, and the TPDO1 velocity
    actual the controller itself decoded."""
    _, c, by_t, _, _ = observed_run(REPO / "scenarios" / "cia402" / "postures" / "forward.yaml")
    rows = [i for i, t in enumerate(c["t_s"]) if round(t * 1e9) in by_t
            and c["cmd_frames_left"][i] == 1 and c["cmd_frames_right"][i] == 1]
    assert len(rows) > len(c["t_s"]) // 2
    ticks = [by_t[round(c["t_s"][i] * 1e9)] for i in rows]
    half = RPM_AT_WHEEL_RADPS / 2 + 1e-9
    for side, got in (("left", [o.left_radps for o in ticks]),
                      ("right", [o.right_radps for o in ticks])):
        want = c[f"wheel_{side}_cmd_radps"][rows]
        assert np.max(np.abs(np.asarray(got) - want)) <= half, side
        assert np.max(np.abs(want)) > 1.0   # the scenario drives
    # a tick closes at the next one's first command, so it holds the TPDO1 the
    # controller decoded by then: its own row's value, or the next row's
    for side in ("left", "right"):
        meas = np.array([getattr(o, f"{side}_meas_radps") for o in ticks[:-1]])
        col = c[f"wheel_{side}_meas_radps"]
        now, nxt = col[rows[:-1]], col[np.array(rows[:-1]) + 1]
        assert np.all((meas == now) | (meas == nxt)), side
        assert np.mean(meas == now) > 0.5 and np.max(np.abs(now)) > 1.0


def test_an_expectation_on_a_command_allows_the_rounding_only_where_given() -> None:
    from hil.checks.expectations import evaluate
    from hil.record.signals import BASE_COLUMNS, Signals
    from hil.scenario.expect import BoundsExpect, ReachesExpect

    v_err = drive_frames(CIA).command_error()[0]
    back = -CIA.limits.v_back_max_mps
    cap = BoundsExpect(name="capped", check="bounds", signal="v_cmd_mps", min=back,
                       max=back + 0.01, from_s=0.0)
    reach = ReachesExpect(name="reaches the cap", check="reaches", signal="v_cmd_mps",
                          value=back - 2 * v_err, tolerance=0.0, within_s=1.0, from_s=0.0)
    t = np.array([0.0, 0.002])
    cols = {c: np.zeros(2) for c in BASE_COLUMNS}
    cols.update(t_s=t, v_cmd_mps=np.full(2, back - v_err / 2))   # half the rounding beyond
    sig = Signals(columns=cols, adc_channels=())
    assert [r.verdict for r in evaluate([cap, reach], sig)] == ["fail", "fail"]
    got = evaluate([cap, reach], sig, {"v_cmd_mps": v_err, "omega_cmd_radps": 1.0})
    assert [r.verdict for r in got] == ["pass", "fail"]   # 1.5 v_err from the target
    got = evaluate([cap, reach], sig, {"v_cmd_mps": 2 * v_err})
    assert [r.verdict for r in got] == ["pass", "pass"]
