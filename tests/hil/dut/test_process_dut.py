"""``hil run --dut process``: the scenarios of scenarios/process/ against
``qolo-controller`` as its own process on udp_multicast, observed on the bus
(hil/dut/process.py), meet their expectations; options and scenarios process mode
cannot honour are refused (exit 2, one line)."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from tests.support.can_env import udp_multicast_unusable, unique_udp_group
from tests.support.host_stall import rerun_if_stalled
from tests.support.processes import run
from tests.support.timing_checks import PROCESS_TIMING

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

REPO = Path(__file__).resolve().parents[3]
PROCESS_DIR = REPO / "scenarios" / "process"


def _hil(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    # it starts the program (qolo-controller): both end with the call
    return run([sys.executable, "-m", "hil.cli.main", "run", *args], timeout, cwd=REPO,
               text=True)


@pytest.fixture(scope="module")
def process_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, Path, dict]:
    """All seven scenarios of scenarios/process/ run once for the module (the slow part):
    (exit code, stderr, out folder, report.json). A run that fails other than on timing
    while the host stalled (tests/support/host_stall.py) is run once more, and that run
    is the one judged."""
    why = udp_multicast_unusable(unique_udp_group(0x13))
    if why is not None:
        pytest.skip(f"udp_multicast unusable: {why}")
    base = tmp_path_factory.mktemp("process")

    def attempt(n: int) -> tuple[int, str, Path, dict]:
        out = base / ("out" if n == 0 else "out_rerun")
        r = _hil("--dut", "process", str(PROCESS_DIR), "--out", str(out), "-q")
        return r.returncode, r.stderr, out, json.loads((out / "report.json").read_text())

    return rerun_if_stalled(attempt, lambda r: _acceptable(r[0], r[3]),
                            "hil run --dut process scenarios/process/")


def _timing(scenario: dict) -> set[str]:
    """The checks of ``scenario`` that this machine's load may fail: the loop's timing as
    the bus shows it (:data:`PROCESS_TIMING`). ``cycle.frames`` is not one of them: a tick without
    its frames was the flight recorder's writer thread holding the interpreter while the
    real-time loop waited for it (the writer now runs in a process of its own,
    firmware_bridge/recorder/host.py), and it is required again."""
    return set(PROCESS_TIMING)


def _failed(report: dict) -> dict[str, object]:
    """Scenario -> its failing checks (name, detail), or its error, for each that did not
    pass."""
    return {s["name"]: [(c["name"], c["detail"]) for c in s["checks"] if c["verdict"] == "fail"]
            or s.get("error") for s in report["scenarios"] if s["verdict"] != "pass"}


def _acceptable(code: int, report: dict) -> bool:
    """Exit 0, or 1 with only timing checks failed (judged and reported, not required
    here: they depend on this machine's load, as in tests/hil/run/test_bench.py)."""
    results = {s["name"]: s for s in report["scenarios"]}
    timing_only = all(isinstance(f, list) and {c for c, _ in f} <= _timing(results[n])
                      for n, f in _failed(report).items())
    return code == 0 or (code == 1 and timing_only)


@pytest.mark.slow
def test_process_scenarios_meet_their_expectations(
        process_run: tuple[int, str, Path, dict]) -> None:
    code, stderr, out, report = process_run
    results = {s["name"]: s for s in report["scenarios"]}
    # every tick's frames (cycle.frames) are required; the loop's timing is reported
    assert _acceptable(code, report), "\n".join(
        [f"{n}: {f}" for n, f in _failed(report).items()] + [stderr[-2000:]])
    assert set(results) == {"forward", "backward_one_thumb", "lean_at_power_up",
                            "sensor_out_of_range", "drive_error", "sigkill_driving",
                            "freeze_driving"}
    assert report["meta"]["dut"] == "process"
    for name, s in results.items():
        folder = out / name
        assert (folder / "signals.csv").is_file() and (folder / "can.blf").is_file()
        assert s["outputs"]["trace"] == str(folder / "trace.rrd")
        dut = s["metrics"]["dut"]
        if name == "sigkill_driving":   # killed: died, and when; the drives stopped
            assert dut["exit_code"] == -9 and dut["died"] is True
            assert 3.5 <= dut["killed_t_s"] <= dut["died_t_s"]
            assert dut["drives_idle_t_s"] > dut["killed_t_s"]
            assert {c["name"]: c["verdict"] for c in s["checks"]}["dut.drive_watchdog"] == "pass"
            assert "dut.stopped" not in {c["name"] for c in s["checks"]}  # no end's SIGTERM
        else:
            assert dut["exit_code"] == 0 and dut["died"] is False   # SIGTERM at the end
            # its controlled stop: exit 0 within the bench's bound, its recorder's included
            stopped = next(c for c in s["checks"] if c["name"] == "dut.stopped")
            assert stopped["verdict"] == "pass" and stopped["bound"] == 20.0, stopped
            assert 0.0 < stopped["value"] == pytest.approx(dut["stop_exit_s"], abs=1e-4)
            assert dut["killed_after_stop"] is False
        checks = {c["name"]: c["verdict"] for c in s["checks"]}
        # every always-on check ran, except the one the bus cannot feed
        assert checks["gate.v_ref"] == "not_run"
        assert all(v == "pass" for k, v in checks.items()
                   if k != "gate.v_ref" and k not in _timing(s)), checks
        started = next(c for c in s["checks"] if c["name"] == "dut.started")
        assert 0.0 < started["value"] <= started["bound"] == 30.0
        assert started["value"] == pytest.approx(dut["start_s"], abs=1e-4)  # rounded there
        jitter = next(c for c in s["checks"] if c["name"] == "cycle.jitter")
        assert jitter["verdict"] in ("pass", "fail") and jitter["bound"] == 1_000_000
        assert (jitter["verdict"] == "pass") == (jitter["value"] <= jitter["bound"])
        assert "seen on the bus" in jitter["detail"]
        # judged from the bench's send times and the bus (timing: reported, not required)
        lat = next(c for c in s["checks"] if c["name"] == "latency.sample_to_command")
        assert lat["verdict"] in ("pass", "fail") and lat["bound"] == pytest.approx(0.0025)
        assert lat["verdict"] == "fail" or lat["value"] is None or lat["value"] <= lat["bound"]
    assert (out / "junit.xml").is_file()


def _entities(path: Path) -> dict[str, list]:
    from rerun.chunk import RrdReader  # the SDK's own reader

    out: dict[str, list] = {}
    for ch in RrdReader(path).stream():
        out.setdefault(ch.entity_path.lstrip("/"), []).append(ch)
    return out


def _series(chunks: list) -> tuple[np.ndarray, np.ndarray]:
    """(tick, values rows x k) of a scalar series entity, by tick."""
    ticks: list[int] = []
    rows: list = []
    for ch in chunks:
        if ch.is_static:
            continue   # the series' style
        rb = ch.to_record_batch()
        ticks.extend(rb.column("tick").to_pylist())
        rows.extend(rb.column("Scalars:scalars").to_pylist())
    order = np.argsort(ticks, kind="stable")
    return np.asarray(ticks)[order], np.asarray([rows[i] for i in order], dtype=np.float64)


@pytest.mark.slow
def test_process_runs_write_the_rerun_trace_of_the_observed_table(
        process_run: tuple[int, str, Path, dict]) -> None:
    from rerun.chunk import RrdReader

    from hil.outputs.trace_layout import recording_id_for
    from hil.record.signals import Signals

    _, _, out, _ = process_run
    path = out / "drive_error" / "trace.rrd"
    reader = RrdReader(path)
    assert [r.recording_id for r in reader.recordings()] == [recording_id_for("drive_error")]
    assert reader.blueprints()          # the in-process layout
    reader.store()                      # raises on a file without its footer (clean close)
    ents = _entities(path)
    assert {"velocity/v", "velocity/omega", "wheels/left", "wheels/right", "state/controller",
            "state/fault_latched", "pressure/cop/value", "input/adc", "path/world/trail",
            "events/state", "events/fault_cause", "can/bus_load", "can/frames/0x7E0"} <= set(ents)
    sig = Signals.read_csv(out / "drive_error" / "signals.csv")
    ticks, v = _series(ents["velocity/v"])          # ref (not on the bus), cmd, meas
    np.testing.assert_array_equal(ticks, np.arange(len(sig)))
    assert np.isnan(v[:, 0]).all()
    np.testing.assert_allclose(v[:, 1], sig["v_cmd_mps"], rtol=1e-8, atol=1e-8)
    _, state = _series(ents["state/controller"])     # observed states, at their changes
    assert 4.0 in state.ravel()                      # FAULT, from the status frame


#: the checks the status frames feed in a capture (tests/hil/capture/test_check_log_status.py)
STATUS_CHECKS = ("accel.v", "accel.omega", "gate.reverse_stop", "interlock.start",
                 "stop.release", "stop.fault", "cycle.frames")


@pytest.mark.slow
def test_check_log_judges_a_capture_of_the_program_with_its_status_frames(
        process_run: tuple[int, str, Path, dict], tmp_path: Path) -> None:
    from firmware_bridge.states import ControllerState as S
    from hil.cli.main import main

    _, _, out, _ = process_run
    capture = out / "drive_error" / "can.blf"     # the program's own frames, as received
    code = main(["check-log", str(capture), "--vehicle", str(PROCESS_DIR / "vehicles" /
                 "qolo_process.yaml"), "--out", str(tmp_path / "cl"), "--no-trace"])
    report = json.loads((tmp_path / "cl" / "report.json").read_text())
    (res,) = report["scenarios"]
    assert code in (0, 1) and report["meta"]["status_dbc"].endswith("qolo_controller.dbc")
    m = res["metrics"]
    assert m["status_frames_decoded"] is True and m["frames_status_frames"] > 100
    checks = {c["name"]: c["verdict"] for c in res["checks"]}
    judged = {n: checks[n] for n in STATUS_CHECKS}
    assert "not_run" not in judged.values(), judged      # the status frames feed them
    assert checks["gate.v_ref"] == "not_run"           # v_ref is not on the bus
    with (tmp_path / "cl" / "drive_error" / "signals.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))      # the capture's own columns (no v_ref, no ADC)
    assert {S.READY.name, S.DRIVING.name, S.FAULT.name} <= {r["state"] for r in rows}
    assert any(float(r["fault_cause"]) > 0 for r in rows)   # decoded, as observed


def test_a_program_that_does_not_come_up_in_time_fails_dut_started_first(
        tmp_path: Path) -> None:
    """The bench config's observation.program_start_timeout_s (hil run --bench-config)
    bounds the wait for the program's first frame; past it the run ends and its first
    failing check says so (not a timing check)."""
    bench = tmp_path / "bench.yaml"
    bench.write_text("observation:\n  program_start_timeout_s: 0.05\n")
    out = tmp_path / "out"
    r = _hil("--dut", "process", str(PROCESS_DIR / "forward.yaml"), "--bench-config", str(bench),
             "--out", str(out), "-q", timeout=120)
    assert r.returncode == 1, r.stderr[-2000:]
    (scn,) = json.loads((out / "report.json").read_text())["scenarios"]
    first = next(c for c in scn["checks"] if c["verdict"] == "fail")
    assert first["name"] == "dut.started" and first["bound"] == 0.05
    assert "sent no frame within 0.05 s (observation.program_start_timeout_s)" in first["detail"]
    assert scn["metrics"]["dut"]["start_s"] is None


def _short_scenario(folder: Path) -> Path:
    """``folder/short.yaml``: 2 s at neutral (then the end's SIGTERM) on a copy of the
    process suite's vehicles in ``folder/vehicles``."""
    shutil.copytree(PROCESS_DIR / "vehicles", folder / "vehicles")
    scn = folder / "short.yaml"
    scn.write_text("description: neutral for 2 s, then the end's SIGTERM\n"
                   "vehicle: vehicles/qolo_process.yaml\nduration_s: 2\nseed: 1\n"
                   "input:\n  - {t_s: 0, posture: neutral}\n")
    return scn


def test_a_program_still_running_past_the_stop_bound_is_killed_and_fails_dut_stopped(
        tmp_path: Path) -> None:
    """After the end's SIGTERM the bench waits observation.program_stop_timeout_s plus the
    vehicle's recorder.close_timeout_s for the program's exit; past it the bench kills it,
    and dut.stopped fails saying so (exit code -9 in metrics.dut). A vehicle without its
    recorder and a 1 ms bound: no Python program exits that fast."""
    scn = _short_scenario(tmp_path)
    vfile = tmp_path / "vehicles" / "qolo_process.yaml"
    assert "\nrecorder:" not in vfile.read_text()
    vfile.write_text(vfile.read_text() + "recorder:\n  enabled: false\n")
    bench = tmp_path / "bench.yaml"
    bench.write_text("observation:\n  program_stop_timeout_s: 0.001\n")
    out = tmp_path / "out"
    r = _hil("--dut", "process", str(scn), "--bench-config", str(bench), "--out", str(out),
             "-q", timeout=120)
    assert r.returncode == 1, r.stderr[-2000:]
    (res,) = json.loads((out / "report.json").read_text())["scenarios"]
    stopped = next(c for c in res["checks"] if c["name"] == "dut.stopped")
    assert stopped["verdict"] == "fail" and stopped["bound"] == 0.001, stopped
    assert "killed by the bench" in stopped["detail"]
    dut = res["metrics"]["dut"]
    assert dut["exit_code"] == -9 and dut["killed_after_stop"] is True
    assert any("killed by the bench (SIGKILL)" in e["text"] for e in dut["events"])
    # everything else of the run was judged and kept
    assert (out / "short" / "signals.csv").is_file() and (out / "short" / "can.blf").is_file()


def test_bench_config_is_refused_where_no_bench_setting_is_read(tmp_path: Path) -> None:
    bench = tmp_path / "bench.yaml"
    bench.write_text("observation:\n  program_start_timeout_s: 0.05\n")
    r = _hil(str(PROCESS_DIR / "forward.yaml"), "--bench-config", str(bench),
             "--out", str(tmp_path / "x"))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--bench-config" in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()   # nothing written


def test_process_mode_refuses_what_it_cannot_honour(tmp_path: Path) -> None:
    for extra, flag in ((["--update-golden"], "--update-golden"), (["-j", "2"], "-j"),
                        (["--live", "rerun+http://127.0.0.1:1/proxy"], "--live")):
        r = _hil("--dut", "process", *extra, str(PROCESS_DIR), "--out", str(tmp_path / "x"))
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and flag in lines[0] and "--dut process" in lines[0]
        assert "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()   # nothing written


def test_a_scenario_with_a_bench_side_bus_fault_is_refused(tmp_path: Path) -> None:
    r = _hil("--dut", "process", "scenarios/faults/can_send_failure.yaml",
             "--out", str(tmp_path / "x"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "can_send_failure" in lines[0] and "in-process only" in lines[0]
    assert not (tmp_path / "x").exists()


def test_an_expectation_on_a_signal_the_bus_cannot_show_is_refused_up_front() -> None:
    """The controller's reference before limiting is not on the bus: a scenario that
    expects something of it is refused in process mode, naming the expectation (before,
    it ran and failed on a signal missing from the observed table)."""
    from hil.dut.process import NOT_OBSERVABLE, process_unsupported
    from hil.scenario.expect import expectation_signals
    from hil.scenario.load import load_scenario

    why = process_unsupported(load_scenario(REPO / "scenarios/backward/no_thumbs.yaml"))
    assert why is not None and why.startswith("expect[1] (no negative reference): v_ref_mps")
    for path in sorted(PROCESS_DIR.glob("*.yaml")):   # the process suite expects none of it
        scn = load_scenario(path)
        assert not any(set(expectation_signals(e)) & set(NOT_OBSERVABLE) for e in scn.expect)
        assert process_unsupported(scn) is None, path


def test_skip_unsupported_runs_the_others_and_lists_the_skipped(tmp_path: Path) -> None:
    """--skip-unsupported: a scenario the mode cannot run is named with its reason and
    listed in report.json; the others run (their verdicts are the wall clock's): here a
    2 s scenario of the process suite's vehicle."""
    scn = _short_scenario(tmp_path)
    out = tmp_path / "x"
    r = _hil("--dut", "process", "--skip-unsupported", "--no-trace", "-q",
             str(scn), "scenarios/faults/sensor_nan.yaml", "--out", str(out))
    assert r.returncode in (0, 1), r.stderr
    assert "skipped scenarios/faults/sensor_nan.yaml: faults: sensor_nan" in r.stderr
    rep = json.loads((out / "report.json").read_text())
    assert [s["name"] for s in rep["scenarios"]] == ["short"]
    assert [k["file"] for k in rep["meta"]["skipped"]] == ["scenarios/faults/sensor_nan.yaml"]


def test_dut_kill_s_is_validated_and_refused_in_process(tmp_path: Path) -> None:
    import yaml

    from firmware_bridge.errors import ConfigError
    from hil.run.runner import RunOptions, run_scenario_file
    from hil.scenario.load import load_scenario

    src = PROCESS_DIR / "sigkill_driving.yaml"
    data = yaml.safe_load(src.read_text())
    data["dut_kill_s"] = 5.0
    bad = PROCESS_DIR / "vehicles" / ".." / f".bad_kill_{tmp_path.name}.yaml"
    bad.write_text(yaml.safe_dump(data))
    try:
        with pytest.raises(ConfigError, match=r"dut_kill_s: must be before duration_s"):
            load_scenario(bad)
    finally:
        bad.unlink()
    res = run_scenario_file(src, tmp_path / "o", RunOptions(trace=False))
    assert res.verdict == "error" and "dut_kill_s: only with hil run --dut process" in res.error


def test_process_scenarios_are_not_collected_in_process() -> None:
    from hil.run.suite import discover

    assert not [p for p in discover([REPO / "scenarios"]) if "process" in p.parts]
    assert discover([PROCESS_DIR])   # named directly, they are found


def _vel(node: int, turns_s: float, t: float) -> can.Message:
    from firmware_bridge.can.odrive import codec as oc

    return can.Message(arbitration_id=oc.arbitration_id(node, oc.CMD_SET_INPUT_VEL),
                       is_extended_id=False, data=oc.pack_set_input_vel(turns_s), timestamp=t)


def test_the_observer_in_process_mode_splits_on_a_repeat_and_keeps_status_rows() -> None:
    import can

    from firmware_bridge.can import status as sf
    from firmware_bridge.config import load_vehicle
    from hil.dut.bus_observer import BusObserver

    v = load_vehicle("qolo")
    st = sf.ControllerStatus(4, 3, False, False, 0, 0.0, 0.0, 0.0, 0.0)
    status = can.Message(arbitration_id=sf.STATUS_FRAME_ID, is_extended_id=False,
                         data=sf.encode_status(st), timestamp=0.050)
    # a late tick (0.0031) and the next on time (0.0035): back to back on the bus
    frames = [_vel(0, 1.0, 0.0010), _vel(1, -1.0, 0.0011), _vel(0, 1.0, 0.0031),
              _vel(1, -1.0, 0.0032), _vel(0, 1.0, 0.0035), _vel(1, -1.0, 0.0036), status]
    plain, proc = BusObserver(v), BusObserver(v, split_on_repeat=True, status_rows=True)
    for m in frames:
        plain.on_frame(m)
        proc.on_frame(m)
    a, b = plain.finish(), proc.finish()
    assert [(o.frames_left, o.frames_right) for o in a] == [(1, 1), (2, 2)]
    assert [(o.frames_left, o.frames_right) for o in b] == [(1, 1), (1, 1), (1, 1), (0, 0)]
    assert b[-1].status is not None and b[-1].status.state == 4 and b[-1].v_cmd_mps == 0.0
    # a missing command still shows: left, left (no right in between)
    miss = BusObserver(v, split_on_repeat=True)
    for m in (_vel(0, 1.0, 0.0), _vel(0, 1.0, 0.002), _vel(1, -1.0, 0.0021)):
        miss.on_frame(m)
    assert [(o.frames_left, o.frames_right) for o in miss.finish()] == [(1, 0), (1, 1)]


def test_the_time_tolerance_widens_the_interval_never_the_limit() -> None:
    import numpy as np

    from firmware_bridge.config import load_vehicle
    from hil.checks.always_on import check_watchdogs
    from hil.checks.base import CheckContext
    from hil.record.results import InjectedFault
    from hil.record.signals import BASE_COLUMNS, Signals

    v = load_vehicle("qolo")
    t = np.round(np.arange(0.0, 1.1, 0.0005), 6)
    fault = [InjectedFault(1.0, None, "sensor_stale", 0.010)]  # allow 0.010 + one tick

    def judged(latched_at: float, tol: float) -> bool:
        cols = {c: np.zeros(t.size) for c in BASE_COLUMNS}
        cols.update(t_s=t, fault_latched=(t >= latched_at).astype(float))
        ctx = CheckContext.from_vehicle(v, fault, time_tolerance_s=tol)
        return check_watchdogs(Signals(columns=cols, adc_channels=()), ctx).passed

    assert judged(1.0115, 0.0) and not judged(1.0135, 0.0)
    assert judged(1.0135, 0.004)                 # observed up to 4 ms late
    assert not judged(1.0175, 0.004)             # later than that: still a failure


def test_the_pytest_plugin_does_not_collect_process_scenarios() -> None:
    r = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                        "-p", "no:cacheprovider", "scenarios/process", "scenarios/postures"],
                       cwd=REPO, capture_output=True, text=True, timeout=300, check=False)
    items = [ln for ln in r.stdout.splitlines() if "::" in ln]
    assert items and not [ln for ln in items if "scenarios/process" in ln], r.stdout[-2000:]
