"""``hil inject``: a scenario's stimulus or a recording CSV to a running program's
injection port in wall-clock time, received here by the program's own end of the
port (:class:`firmware_bridge.adc.inject.InjectAdc`); bad input one line, exit 2,
nothing sent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.adc.inject import InjectAdc
from firmware_bridge.config import load_vehicle
from hil.cli.main import main
from hil.dut.inject_client import recording_stream, scenario_stream, send_stream
from hil.scenario.load import load_scenario
from hil.scenario.stimulus import build_stimulus

REPO = Path(__file__).resolve().parents[3]
FORWARD = REPO / "scenarios" / "postures" / "forward.yaml"
STALE = REPO / "scenarios" / "faults" / "sensor_stale.yaml"
HIL = [sys.executable, "-m", "hil.cli.main"]


def _scenario(tmp: Path, duration_s: float = 0.4, extra: str = "") -> Path:
    p = tmp / "short.yaml"
    p.write_text(f"description: a short forward lean\nvehicle: qolo\nduration_s: {duration_s}\nseed: 3\n"
                 "input:\n  - {t_s: 0, posture: forward}\n" + extra, encoding="utf-8")
    return p


def _drain(adc: InjectAdc, until_s: float) -> None:
    end = time.monotonic() + until_s
    while time.monotonic() < end:
        adc.read(time.monotonic_ns())
        time.sleep(0.002)


def test_scenario_stream_is_the_runs_stimulus() -> None:
    """The samples sent are the ones hil run --dut process sends for the same seed."""
    stream, vehicle = scenario_stream(FORWARD)
    scn = load_scenario(FORWARD)
    _cal, rng_stim, _sim = np.random.default_rng(scn.seed).spawn(3)
    stim = build_stimulus(scn, scn.resolved.vehicle, scn.resolved.profile, rng_stim)
    np.testing.assert_array_equal(stream.values, stim.values)
    np.testing.assert_array_equal(stream.t_ns, stim.t_ns)
    assert vehicle.name == scn.resolved.vehicle.name


def test_stale_sensor_samples_are_held_back() -> None:
    stream, _ = scenario_stream(STALE)
    assert stream.frozen.any() and not stream.frozen.all()


@pytest.mark.wallclock
def test_every_sample_reaches_the_port_in_order_and_in_time(tmp_path: Path) -> None:
    stream, vehicle = scenario_stream(_scenario(tmp_path))
    adc = InjectAdc(vehicle.channels, "127.0.0.1:0", time.monotonic_ns())
    try:
        t0 = time.monotonic()
        summary = send_stream(stream, adc.bound_address)
        took_s = time.monotonic() - t0
        _drain(adc, 0.05)
        c = adc.counters
        assert summary.sent == len(stream.t_ns) == c.accepted
        assert c.received == c.accepted and c.lost == 0 and c.out_of_order == 0
        assert adc.read(time.monotonic_ns()) is not None
        # wall-clock pacing: not all at once (a generous sanity bound, not a timing test)
        assert took_s >= 0.9 * stream.duration_s
    finally:
        adc.close()


@pytest.mark.wallclock
def test_a_stop_request_ends_the_stream_early(tmp_path: Path) -> None:
    stream, vehicle = scenario_stream(_scenario(tmp_path, duration_s=5.0))
    adc = InjectAdc(vehicle.channels, "127.0.0.1:0", time.monotonic_ns())
    stop = threading.Event()
    threading.Timer(0.3, stop.set).start()
    try:
        summary = send_stream(stream, adc.bound_address, should_stop=stop.is_set)
    finally:
        adc.close()
    assert summary.interrupted and 0 < summary.sent < len(stream.t_ns)


def test_recording_csv_rows_each_sent_once(tmp_path: Path) -> None:
    vehicle = load_vehicle("qolo")
    csv = tmp_path / "rec.csv"
    rows = ["t_s," + ",".join(vehicle.channels)]
    rate = vehicle.intent.rate_hz
    rows += [f"{k / rate:.6f}," + ",".join(f"{100 + k:.1f}" for _ in vehicle.channels)
             for k in range(30)]
    csv.write_text("\n".join(rows) + "\n", encoding="utf-8")
    stream = recording_stream(csv, vehicle)
    sent = stream.values[~stream.frozen]
    assert len(sent) == 30
    np.testing.assert_allclose(sent[:, 0], 100 + np.arange(30))


@pytest.mark.wallclock
def test_cli_sends_a_scenario_with_progress_and_exit_0(tmp_path: Path) -> None:
    vehicle = load_vehicle("qolo")
    adc = InjectAdc(vehicle.channels, "127.0.0.1:0", time.monotonic_ns())
    try:
        host, port = adc.bound_address
        cp = subprocess.run([*HIL, "inject", str(_scenario(tmp_path, 1.3)), "--address",
                             f"{host}:{port}"], capture_output=True, text=True, timeout=60,
                            cwd=REPO, check=False)
        _drain(adc, 0.05)
        assert cp.returncode == 0, cp.stderr
        assert "t = 1.0 s of" in cp.stderr and "done:" in cp.stderr
        assert adc.counters.accepted == len(scenario_stream(tmp_path / "short.yaml")[0].t_ns)
    finally:
        adc.close()


@pytest.mark.wallclock
def test_cli_sigint_exits_130_with_how_far_it_got(tmp_path: Path) -> None:
    # the signal once it is sending (its first progress line, after its handler is in
    # place): a fixed delay raced the start-up on a loaded machine, where a SIGINT before
    # the handler is ignored if the test run inherited it ignored (started in background)
    p = subprocess.Popen([*HIL, "inject", str(_scenario(tmp_path, 20.0)), "--address",
                          "127.0.0.1:9"], stderr=subprocess.PIPE, text=True, cwd=REPO)
    lines: list[str] = []
    try:
        assert p.stderr is not None
        for line in p.stderr:
            lines.append(line)
            if line.startswith("inject: t = "):
                break
        p.send_signal(signal.SIGINT)
        _out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
    err = "".join(lines) + err
    assert p.returncode == 130, err
    assert "stopped by SIGINT" in err and "Traceback" not in err


@pytest.mark.parametrize(("args", "expected"), [
    (["scenarios/faults/drive_silent.yaml"], "faults[0].kind: drive_silent needs the bench"),
    (["scenarios/riders/p1_calibrated.yaml"], "calibrate"),
    (["no/such.yaml"], "no/such.yaml"),
    (["rec.csv"], "needs --vehicle"),
    (["rec.csv", "--vehicle", "qolo", "--seed", "1"], "--seed"),
    (["scenarios/postures/forward.yaml", "--address", "nohost"], "--address"),
    (["scenarios/postures/forward.yaml", "--vehicle", "qolo_row8"], "--vehicle"),
    (["scenarios/postures/forward.yaml", "--seed", "-1"], "--seed"),
    (["scenarios/postures/forward.yaml", "--seed", "x"], "--seed"),
    (["notes.txt"], "expected a scenario (.yaml) or a recording (.csv)"),
])
def test_bad_input_is_one_line_exit_2(args: list[str], expected: str,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    try:
        code = main(["inject", *args])
    except SystemExit as exc:   # an argparse refusal
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert expected in err and len(err.strip().splitlines()) == 1, err
