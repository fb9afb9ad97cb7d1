"""Process replay of a flight recording (hil replay-log) and a recording made into a
scenario (hil scenario-from-log): exact recordings of in-process runs
(tests/support/recorded_run.py) replay identically; a change to the controller or the
vehicle file is caught at its first tick; a recording cut short replays its whole part."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from firmware_bridge.errors import ConfigError
from firmware_bridge.recorder.reader import open_recording
from firmware_bridge.safety.limits import MotionLimiter
from hil.cli.main import main as hil_main
from hil.field.log_replay import first_drop_ns, recorded_config, replay_recording
from hil.field.log_scenario import make_scenario
from hil.run.runner import RunOptions, run_scenario_file
from tests.support.recorded_run import record_scenario

REPO = Path(__file__).resolve().parents[3]
FORWARD = REPO / "scenarios" / "postures" / "forward.yaml"


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return record_scenario(FORWARD, tmp_path_factory.mktemp("rec"), stop_requested_s=6.0)


def test_the_replay_matches_every_tick_and_the_checks_pass(recording: list[Path]) -> None:
    rec = open_recording(recording)
    vehicle, profile = recorded_config(rec)
    report = replay_recording(rec, vehicle, profile)
    assert report.divergence is None and report.differing_ticks == 0
    assert report.motion_ticks == 4000 and report.intent_ticks == 1200
    assert report.checks and not [c for c in report.checks if c.failed]


def test_a_changed_limiter_is_caught_at_its_first_tick(recording: list[Path],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    step = MotionLimiter.step

    def slower(self: MotionLimiter, v: float, w: float, **kw: bool):  # type: ignore[no-untyped-def]
        return step(self, 0.9 * v, w, **kw)
    monkeypatch.setattr(MotionLimiter, "step", slower)
    rec = open_recording(recording)
    report = replay_recording(rec, *recorded_config(rec))
    d = report.divergence
    assert d is not None and d.signal == "v_cmd_mps" and report.differing_ticks > 100
    # the first tick the rider's forward lean reaches the command (input from t = 1 s)
    assert 1.0 <= d.t_s <= 3.0 and d.recorded > d.now > 0.0


def test_another_vehicle_file_of_the_same_vehicle_is_caught(recording: list[Path],
                                                            tmp_path: Path) -> None:
    rec = open_recording(recording)
    v = tmp_path / "qolo.yaml"
    v.write_text(rec.vehicle_text.replace("a_max_mps2: 1.5", "a_max_mps2: 1.2"))
    report = replay_recording(rec, *recorded_config(rec, v))
    assert report.divergence is not None and report.divergence.signal == "v_cmd_mps"
    other = tmp_path / "other.yaml"
    other.write_text(rec.vehicle_text.replace("name: qolo", "name: qolo_other"))
    with pytest.raises(ConfigError, match="recorded on vehicle 'qolo'"):
        recorded_config(rec, other)


def test_a_recording_cut_short_replays_its_whole_chunks(recording: list[Path],
                                                        tmp_path: Path) -> None:
    cut = tmp_path / recording[0].name
    data = recording[0].read_bytes()
    cut.write_bytes(data[:len(data) * 6 // 10])
    rec = open_recording([cut])
    assert rec.notes and "cut short" in rec.notes[0]
    report = replay_recording(rec, *recorded_config(rec))
    assert report.divergence is None and 0 < report.motion_ticks < 4000


def test_records_dropped_by_a_full_queue_end_the_replay_there(tmp_path: Path) -> None:
    files = record_scenario(FORWARD, tmp_path / "rec", wait_for_writer=False,
                            queue_records=1024)
    rec = open_recording(files)
    drop_ns = first_drop_ns(rec)
    assert drop_ns is not None  # simulated time outran the writer: the queue filled
    report = replay_recording(rec, *recorded_config(rec))
    assert report.matches and 0 < report.end_s < drop_ns / 1e9
    assert any("dropped records from t = " in n for n in report.notes), report.notes
    whole = open_recording(record_scenario(FORWARD, tmp_path / "whole", queue_records=1024))
    assert first_drop_ns(whole) is None  # waited for: nothing dropped


def test_replay_log_cli_bad_input_is_one_line_and_exit_2(recording: list[Path], tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    bad = tmp_path / "foreign.mcap"
    bad.write_bytes(b"not an mcap at all")
    out = tmp_path / "out"
    assert hil_main(["replay-log", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not an MCAP file" in err[0] and not out.exists()
    assert hil_main(["replay-log", str(recording[0]), "--out", str(out)]) == 0
    assert (out / "replay.json").is_file() and (out / "signals.csv").is_file()
    assert "identical to the recording" in capsys.readouterr().out


def test_a_recording_made_a_scenario_passes_with_the_recorded_commands_as_golden(
        recording: list[Path], tmp_path: Path) -> None:
    rec = open_recording(recording)
    made = make_scenario(rec, *recorded_config(rec), tmp_path / "scn", "field")
    assert made.scenario.is_file() and (tmp_path / "scn" / "field.golden.npz").is_file()
    res = run_scenario_file(made.scenario, tmp_path / "run", RunOptions(trace=False))
    golden = next(c for c in res.checks if c.name == "golden")
    assert res.verdict == "pass" and golden.passed, [c for c in res.checks if not c.passed]


def test_a_window_of_a_recording_and_a_window_outside_it(recording: list[Path],
                                                         tmp_path: Path) -> None:
    rec = open_recording(recording)
    made = make_scenario(rec, *recorded_config(rec), tmp_path / "w", "w", until_s=3.0)
    assert made.end_s == pytest.approx(3.0, abs=0.003)
    res = run_scenario_file(made.scenario, tmp_path / "run", RunOptions(trace=False))
    assert res.verdict == "pass"
    with pytest.raises(ConfigError, match="outside the recording"):
        make_scenario(rec, *recorded_config(rec), tmp_path / "x", "x", from_s=99.0)
    out = tmp_path / "cli"
    assert hil_main(["scenario-from-log", str(recording[0]), "--out", str(out),
                     "--until-s", "99"]) == 2
    assert not out.exists()  # nothing written, not even the folder


def test_a_sensor_nan_is_refused_in_one_line_and_a_window_before_it_passes(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = record_scenario(REPO / "scenarios" / "faults" / "sensor_nan.yaml", tmp_path / "rec")
    out = tmp_path / "scn"
    assert hil_main(["scenario-from-log", *map(str, files), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "= nan: a replay CSV holds finite values only" in err[0], err
    assert not out.exists()
    t_nan = float(err[0].split("the sample at t = ")[1].split(" s")[0])
    rec = open_recording(files)
    made = make_scenario(rec, *recorded_config(rec), out, "before", until_s=t_nan - 0.1)
    res = run_scenario_file(made.scenario, tmp_path / "run", RunOptions(trace=False))
    assert res.verdict == "pass", [c for c in res.checks if not c.passed]


def test_a_controller_change_fails_the_scenario_golden(recording: list[Path], tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    rec = open_recording(recording)
    made = make_scenario(rec, *recorded_config(rec), tmp_path / "scn", "field")
    step = MotionLimiter.step
    monkeypatch.setattr(MotionLimiter, "step",
                        lambda self, v, w, **kw: step(self, 0.9 * v, w, **kw))
    res = run_scenario_file(made.scenario, tmp_path / "run", RunOptions(trace=False))
    golden = next(c for c in res.checks if c.name == "golden")
    assert golden.failed and "v_cmd_mps differs" in golden.detail


def test_export_of_a_bench_run_opens_as_a_recording(tmp_path: Path) -> None:
    shutil.copy(FORWARD, tmp_path / "forward.yaml")
    shutil.copy(FORWARD.with_name("forward.golden.npz"), tmp_path / "forward.golden.npz")
    assert hil_main(["run", str(tmp_path / "forward.yaml"), "--out", str(tmp_path / "run"),
                     "-q", "--no-trace"]) == 0
    run = tmp_path / "run" / "forward"
    assert hil_main(["export", str(run), "--mcap"]) == 0
    rec = open_recording([run / "run.mcap"])
    topics = {r.topic for r in rec.records()}
    assert {"/cmd_vel", "/odom", "/can/tx", "/can/rx", "/qolo/motion", "/qolo/adc",
            "/qolo/intent", "/qolo/transition"} <= topics
    assert rec.meta["program"] == "hil export" and rec.meta["vehicle"] == "qolo"
