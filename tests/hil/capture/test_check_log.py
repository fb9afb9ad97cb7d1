"""``hil check-log``: captures the bench wrote, the same logs edited to break each check
they can run, a log converted by ``python -m can.logconvert``, a candump text log, and
bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.can.odrive.dbc import dbc_for_nodes
from firmware_bridge.config import load_vehicle
from hil.capture.decode import decode_capture
from hil.capture.status_frames import STATUS_DBC_PATH, default_decoder
from hil.checks.always_on import CHECK_SIGNALS
from hil.cli.main import main
from hil.record.signals import Signals
from hil.run.runner import RunOptions, run_scenario_file

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

REPO = Path(__file__).resolve().parents[3]
VEHICLE = load_vehicle("qolo")
DB = dbc_for_nodes([VEHICLE.drive.node_ids.left, VEHICLE.drive.node_ids.right],
                   VEHICLE.drive.firmware)
#: the checks a capture of the drives' frames alone can run (no status frames)
DRIVE_ONLY = ("speed.v_max", "speed.v_back_max", "speed.omega_max", "speed.wheel_max")
#: float32 motor turns/s on the wire, converted to wheel rad/s (and m/s)
WIRE_TOL = 1e-5


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A shipped scenario run by the bench; its folder holds can.blf and signals.csv."""
    out = tmp_path_factory.mktemp("bench") / "turn_left"
    res = run_scenario_file(REPO / "scenarios/postures/turn_left.yaml", out,
                            RunOptions(trace=False))
    assert res.verdict == "pass", res.failures
    return out


def _check_log(capture: Path, out: Path, *extra: str) -> tuple[int, dict]:
    rc = main(["check-log", str(capture), "--vehicle", "qolo", "--out", str(out), "--no-trace",
               *extra])
    report = out / "report.json"
    return rc, json.loads(report.read_text()) if report.exists() else {}


def _verdicts(report: dict) -> dict[str, str]:
    return {c["name"]: c["verdict"] for c in report["scenarios"][0]["checks"]}


def test_bench_log_rebuilds_the_runs_commands(bench_run: Path) -> None:
    dec = decode_capture(bench_run / "can.blf", VEHICLE)
    run = Signals.read_csv(bench_run / "signals.csv")
    got = dec.signals.columns
    # the capture's rows are the run's ticks: match them by time
    idx = np.searchsorted(run["t_s"], got["t_s"] - 1e-9)
    keep = (idx < len(run)) & (np.abs(run["t_s"][np.minimum(idx, len(run) - 1)] - got["t_s"])
                              < 1e-9)
    assert keep.sum() >= len(run) - 1
    live = run["state"][idx[keep]] >= 1  # after BOOT (start-up sends extra zero frames)
    for col in ("wheel_left_cmd_radps", "wheel_right_cmd_radps", "v_cmd_mps",
                "omega_cmd_radps"):
        np.testing.assert_allclose(got[col][keep], run[col][idx[keep]], atol=WIRE_TOL,
                                   err_msg=col)
    for col in ("cmd_frames_left", "cmd_frames_right"):
        np.testing.assert_array_equal(got[col][keep][live], run[col][idx[keep]][live])
    # measured speeds: the last encoder estimate at each tick, as the controller held it
    meas = got["wheel_left_meas_radps"][keep][live]
    np.testing.assert_allclose(meas, run["wheel_left_meas_radps"][idx[keep]][live], atol=WIRE_TOL)
    assert np.max(np.abs(got["omega_cmd_radps"])) > 0.3  # it turns: the data is not trivial


def test_bench_log_checks(bench_run: Path, tmp_path: Path) -> None:
    rc, report = _check_log(bench_run / "can.blf", tmp_path / "out")
    assert rc == 0
    v = _verdicts(report)
    assert set(v) == set(CHECK_SIGNALS)
    assert all(v[n] == "pass" for n in DRIVE_ONLY)
    if default_decoder() is None:  # without the status DBC the rest need its signals
        not_run = {c["name"]: c["detail"] for c in report["scenarios"][0]["checks"]
                   if c["verdict"] == "not_run"}
        assert set(not_run) == set(CHECK_SIGNALS) - set(DRIVE_ONLY)
        assert "needs signals state, fault_latched" in not_run["accel.v"]
        assert "the injected faults" in not_run["watchdog.reaction"]
    out = tmp_path / "out"
    assert (out / "junit.xml").is_file()
    assert (out / "turn_left" / "signals.csv").is_file()


def _edit(src: Path, dst: Path, fn: Callable[[str, float, float], float],
          t_from: float, t_until: float) -> Path:
    """Copy a capture, re-encoding (with the DBC) each Set_Input_Vel in [t_from, t_until] s
    (capture time) as ``fn(side, t, wheel_radps)`` wheel rad/s."""
    k = {s: VEHICLE.geometry.gear_ratio * getattr(VEHICLE.drive.wheel_signs, s) / (2 * np.pi)
         for s in ("left", "right")}
    ids = {DB.get_message_by_name(f"Axis{VEHICLE.drive.node_ids.left}_Set_Input_Vel").frame_id:
           "left",
           DB.get_message_by_name(f"Axis{VEHICLE.drive.node_ids.right}_Set_Input_Vel").frame_id:
           "right"}
    with can.LogReader(str(src)) as reader:
        msgs = list(reader)
    t0 = msgs[0].timestamp
    with can.Logger(str(dst)) as log:
        for m in msgs:
            t = m.timestamp - t0
            side = ids.get(m.arbitration_id)
            if side is not None and t_from <= t <= t_until:
                vals = DB.decode_message(m.arbitration_id, m.data)
                wheel = float(vals["Input_Vel"]) / k[side]
                vals["Input_Vel"] = fn(side, t, wheel) * k[side]
                m = can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                is_extended_id=False, channel=m.channel,
                                data=DB.encode_message(m.arbitration_id, vals))
            log.on_message_received(m)
    return dst


#: check -> an edit of the wheel commands (side, t, wheel rad/s) -> rad/s that breaks it
#: and no other check (Qolo: r 0.152 m, track 0.548 m, wheel limit 9.94 rad/s)
BREAKS: dict[str, Callable[[str, float, float], float]] = {
    "speed.v_max": lambda side, t, w: 9.9,                             # v 1.505 m/s
    "speed.v_back_max": lambda side, t, w: -6.0,                       # v -0.91 m/s
    "speed.omega_max": lambda side, t, w: 4.0 if side == "right" else -4.0,  # 2.2 rad/s
    "speed.wheel_max": lambda side, t, w: 10.5 if side == "left" else 9.0,   # v 1.48 m/s
}


@pytest.mark.parametrize("check", sorted(BREAKS))
def test_edited_log_breaks_the_check(bench_run: Path, tmp_path: Path, check: str) -> None:
    src = bench_run / "can.blf"
    edited = _edit(src, tmp_path / "edited.blf", BREAKS[check], 5.0, 5.2)
    rc, report = _check_log(edited, tmp_path / "out")
    assert rc == 1
    failed = {c["name"]: c for c in report["scenarios"][0]["checks"] if c["verdict"] == "fail"}
    # the edit is a step in the command: the acceleration checks (which run, as the capture
    # carries the controller's status frames) fail with it, a reverse step with the gate
    # closed fails gate.reverse_stop too, and nothing else does
    also = {"accel.v", "accel.omega"} | ({"gate.reverse_stop"} if check == "speed.v_back_max"
                                         else set())
    assert check in failed and set(failed) - {check} <= also, failed
    assert 5.0 - 0.01 <= failed[check]["t_s"] <= 5.2 + 0.01  # the evidence points at the edit
    # the untouched log passes the same check
    rc, report = _check_log(src, tmp_path / "clean")
    assert _verdicts(report)[check] == "pass"


def _logconvert(src: Path, dst: Path) -> Path:
    subprocess.run([sys.executable, "-m", "can.logconvert", str(src), str(dst)], check=True,
                   capture_output=True, timeout=120)
    return dst


@pytest.mark.parametrize("suffix", [".asc", ".log"])
def test_converted_logs_give_the_same_table(bench_run: Path, tmp_path: Path,
                                            suffix: str) -> None:
    """A BLF converted by python -m can.logconvert (ASC, or candump -L text): same rows."""
    conv = _logconvert(bench_run / "can.blf", tmp_path / f"conv{suffix}")
    if suffix == ".log":  # candump -L text: "(1.000000) can0 00D#0000..."
        first = conv.read_text().splitlines()[0]
        assert first.startswith("(") and "#" in first, first
    a = decode_capture(bench_run / "can.blf", VEHICLE).signals.columns
    b = decode_capture(conv, VEHICLE).signals.columns
    assert len(a["t_s"]) == len(b["t_s"])
    np.testing.assert_allclose(a["t_s"], b["t_s"], atol=2e-6)  # ASC/.log keep microseconds
    for col in ("v_cmd_mps", "omega_cmd_radps", "cmd_frames_left", "wheel_right_meas_radps"):
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)
    rc, report = _check_log(conv, tmp_path / "out")
    assert rc == 0 and all(_verdicts(report)[n] == "pass" for n in DRIVE_ONLY)


def test_candump_text_written_by_hand(tmp_path: Path) -> None:
    """A candump -L capture typed as text: one tick at 1.0 s, then at 2 ms; v_max broken."""
    k = VEHICLE.geometry.gear_ratio / (2 * np.pi)
    lines = []
    for i in range(50):
        t = 1.0 + 0.002 * i
        wheel = 12.0 if i == 30 else 1.0  # 12 rad/s at the wheel: 1.82 m/s
        for node, sign in ((0, 1), (1, -1)):
            name = f"Axis{node}_Set_Input_Vel"
            data = DB.encode_message(name, {"Input_Vel": wheel * k * sign, "Input_Torque_FF": 0})
            fid = DB.get_message_by_name(name).frame_id
            lines.append(f"({t:.6f}) can0 {fid:03X}#{data.hex().upper()}")
    cap = tmp_path / "bench.log"
    cap.write_text("\n".join(lines) + "\n")
    rc, report = _check_log(cap, tmp_path / "out")
    assert rc == 1
    c = {c["name"]: c for c in report["scenarios"][0]["checks"]}
    assert c["speed.v_max"]["verdict"] == "fail"
    assert c["speed.v_max"]["t_s"] == pytest.approx(0.060, abs=1e-6)
    assert c["speed.v_back_max"]["verdict"] == "pass"


def _bad(argv: list[str], capsys: pytest.CaptureFixture[str], out: Path) -> str:
    rc = main(["check-log", *argv, "--vehicle", "qolo", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()  # nothing written
    return err


def test_bad_input_unreadable(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / "junk.blf"
    junk.write_bytes(bytes(range(256)) * 4)
    assert "python-can cannot read it" in _bad([str(junk)], capsys, tmp_path / "o1")
    header_only = tmp_path / "header.blf"
    header_only.write_bytes(b"LOGG" + bytes(range(256)) * 4)  # a BLF signature, no frame
    assert "no CAN frames" in _bad([str(header_only)], capsys, tmp_path / "o4")
    odd = tmp_path / "capture.xyz"
    odd.write_text("hello\n")
    assert "capture.xyz" in _bad([str(odd)], capsys, tmp_path / "o2")
    assert "no such capture" in _bad([str(tmp_path / "none.blf")], capsys, tmp_path / "o3")


def test_bad_input_no_drive_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cap = tmp_path / "other.log"
    cap.write_text("".join(f"({i * 0.01:.6f}) can0 123#0102\n" for i in range(20)))
    err = _bad([str(cap)], capsys, tmp_path / "o")
    assert "no frame of the vehicle's drives" in err


def test_bad_input_dbc_mismatch(bench_run: Path, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    """Set_Input_Vel of the right id but 4 bytes long: the DBC does not describe this bus."""
    with can.LogReader(str(bench_run / "can.blf")) as reader:
        msgs = list(reader)
    cap = tmp_path / "short.blf"
    with can.Logger(str(cap)) as log:
        for m in msgs:
            if m.arbitration_id & 0x1F == 0x00D:
                m = can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                is_extended_id=False, data=m.data[:4], channel=m.channel)
            log.on_message_received(m)
    err = _bad([str(cap)], capsys, tmp_path / "o")
    assert "frame 0x00D" in err and "DBC mismatch" in err


def test_expect_file(bench_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "expect.yaml"
    good.write_text("expect:\n  - {name: turns left, check: bounds, signal: omega_cmd_radps, "
                    "min: 0.3, from_s: 3.5, until_s: 5.5}\n"
                    "  - {name: too fast, check: never, signal: v_cmd_mps, op: '>', "
                    "value: 0.3}\n")
    rc, report = _check_log(bench_run / "can.blf", tmp_path / "out", "--expect", str(good))
    v = _verdicts(report)
    assert v["expect:turns left"] == "pass" and v["expect:too fast"] == "fail" and rc == 1
    if default_decoder() is None:
        bad = tmp_path / "bad.yaml"
        bad.write_text("expect:\n  - {name: p, check: bounds, signal: pressure, max: 1}\n")
        err = _bad([str(bench_run / "can.blf"), "--expect", str(bad)], capsys, tmp_path / "o")
        assert "expect[0].signal" in err and "status frames" in err


def test_status_dbc_detected_by_file() -> None:
    """The status-frame part switches on with the program's DBC file, and only then."""
    dec = default_decoder()
    assert (dec is not None) == STATUS_DBC_PATH.is_file()


@given(st.lists(st.integers(min_value=1, max_value=400), min_size=1, max_size=60),
       st.floats(min_value=0.0, max_value=0.3e-3), st.integers(min_value=0, max_value=50))
def test_tick_grid_property(gaps: list[int], jitter_s: float, tail: int) -> None:
    """Rows are strictly increasing, one motion period apart across gaps of missing ticks,
    and every tick lands on a row at its own time; the grid runs on to the last frame."""
    from hil.capture.decode import _grid, _ticks

    period = 1.0 / VEHICLE.motion.rate_hz
    tick_idx = np.cumsum([0, *gaps])
    t_frames = np.repeat(tick_idx * period, 2) + np.tile([0.0, jitter_s], len(tick_idx))
    starts, tick_of = _ticks(t_frames, np.tile([0, 1], len(tick_idx)), period)
    assert len(starts) == len(tick_idx) and np.array_equal(tick_of, np.repeat(
        np.arange(len(tick_idx)), 2))
    t_end = float(t_frames[-1] + tail * period)
    rows, row_of = _grid(starts, t_end, period)
    assert np.all(np.diff(rows) > period / 2) and np.all(np.diff(rows) < 1.5 * period)
    np.testing.assert_array_equal(row_of, tick_idx)
    np.testing.assert_allclose(rows[row_of], starts)
    assert rows[-1] <= t_end + 1e-9 and t_end - rows[-1] < period


def test_a_skipped_tick_is_a_missing_tick_unless_the_log_is_a_wall_clock_loops(
        bench_run: Path, tmp_path: Path) -> None:
    """A tick whose commands are all absent (a wall-clock loop that ran late skips the
    tick): without --wall-clock the grid fills it in and cycle.frames fails; with it, the
    skip is lateness (cycle.jitter's), and cycle.frames passes."""
    ids = {DB.get_message_by_name(f"Axis{n}_Set_Input_Vel").frame_id
           for n in (VEHICLE.drive.node_ids.left, VEHICLE.drive.node_ids.right)}
    with can.LogReader(str(bench_run / "can.blf")) as reader:
        msgs = list(reader)
    t0 = msgs[0].timestamp
    gap = tmp_path / "skipped.blf"
    with can.Logger(str(gap)) as log:
        for m in msgs:   # the tick at 3.0 s: no frame at all (a skipped tick)
            if not (2.9995 <= m.timestamp - t0 <= 3.0015 and m.arbitration_id in ids):
                log.on_message_received(m)
    rc, report = _check_log(gap, tmp_path / "filled")
    assert rc == 1 and _verdicts(report)["cycle.frames"] == "fail"
    rc, report = _check_log(gap, tmp_path / "wall", "--wall-clock")
    assert _verdicts(report)["cycle.frames"] == "pass", report


def test_a_wall_clock_loops_capture_times_a_stop_on_the_ticks_that_ran(
        bench_run: Path, tmp_path: Path) -> None:
    """A wall-clock loop whose host stalls during a stop (no frame for ten periods, every
    later tick ten periods later: the ramp steps once per tick that ran) still stopped in
    time on the ticks that ran, as the run's own judge times it (TickClock). With
    --wall-clock its capture times it so too and names the lost ticks; read as an
    in-process log (the gap filled in) the same frames are a late stop."""
    run = Signals.read_csv(bench_run / "signals.csv")
    active = run["intent_active"] > 0.5
    release = int(np.flatnonzero(active[:-1] & ~active[1:])[0]) + 1
    period = 1.0 / VEHICLE.motion.rate_hz
    lost = 10   # 20 ms: more than the stop's margin (about 10 ms in this run)
    # after the release as the capture sees it (its first status frame with the intent
    # inactive, up to a status period later) and well before the stop's end (0.14 s)
    cut_s = float(run["t_s"][release]) + VEHICLE.status.period_ns / 1e9 + 2.5 * period
    with can.LogReader(str(bench_run / "can.blf")) as reader:
        msgs = list(reader)
    t0 = msgs[0].timestamp
    stalled = tmp_path / "stalled.blf"
    with can.Logger(str(stalled)) as log:
        for m in msgs:
            if m.timestamp - t0 >= cut_s:
                m.timestamp += lost * period
            log.on_message_received(m)
    _, report = _check_log(stalled, tmp_path / "filled")
    assert _verdicts(report)["stop.release"] == "fail", report

    def report_checks(out: Path) -> list[dict]:
        return json.loads((out / "report.json").read_text())["scenarios"][0]["checks"]

    def release_check(capture: Path, out: Path) -> dict:
        _, report = _check_log(capture, out, "--wall-clock")
        return next(c for c in report["scenarios"][0]["checks"] if c["name"] == "stop.release")

    rel = release_check(stalled, tmp_path / "wall")
    assert rel["verdict"] == "pass", rel
    # the lost ticks taken out exactly: the latency of the capture without the stall
    # (the count also has the start-up's ticks without frames: a difference of two
    # times on the ticks-run clock does not); the note only where a latency was timed
    assert rel["value"] == pytest.approx(release_check(bench_run / "can.blf",
                                                       tmp_path / "plain")["value"], abs=1e-9)
    assert "motion tick(s) without a frame in the capture taken as skipped" in rel["detail"], rel
    fault = next(c for c in report_checks(tmp_path / "wall") if c["name"] == "stop.fault")
    assert fault["detail"] == "no fault latch in the run", fault
