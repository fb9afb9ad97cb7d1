"""``hil bench --dut process --stimulus dac``: the program is external (started here, as a
user would on the vehicle computer, with ``--adc ads1256`` on the device shim), the drives
are ``hil drive-sim`` processes, the bench writes its DAC through the stand-in ``spidev``
(the same environment selects the emulated DAC for it) and observes the bus. One process
scenario passes; bad combinations are refused in one line, exit 2."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from firmware_bridge.config import load_vehicle, nominal_profile_path
from hil.checks.bench import BenchParams
from hil.cli.main import main as hil_main
from hil.sim.pins.emulated import EmulatedPins
from tests.support.can_env import DRIVE_SIM_LAUNCH, udp_bus_or_skip
from tests.support.processes import run, start
from tests.support.timing_checks import PROCESS_TIMING

ROOT = Path(__file__).resolve().parents[3]
VEHICLE = ROOT / "scenarios" / "process" / "vehicles" / "qolo_process.yaml"
SCENARIO = ROOT / "scenarios" / "process" / "forward.yaml"
#: the drive simulators' and the program's real-time priorities, where permitted (as a
#: user starts the program on the vehicle, and as hil run --dut process does)
RT_PRIORITY, DUT_RT_PRIORITY = 20, 30


@pytest.fixture
def bus() -> tuple[str, int]:
    return udp_bus_or_skip(0x5149)


@pytest.mark.wallclock
def test_bench_drives_an_external_program_through_the_dac(
        bus: tuple[str, int], tmp_path: Path, procs: list[subprocess.Popen[str]]) -> None:
    group, port = bus
    vehicle = load_vehicle(VEHICLE)
    assert vehicle.adc_driver.ads1256 is not None
    stimulus = BenchParams().stimulus
    pins = EmulatedPins(vehicle.adc_driver.ads1256, stimulus, dac_on_shim=True)
    try:
        # the DAC's outputs at power-up, as after its set-up: code 0 (the zero-code error)
        pins.shared.write_dac(time.monotonic_ns(), [stimulus.dac.zero_code_error_mv] * 8)
        env = pins.env()
        procs.append(start([sys.executable, "-c", DRIVE_SIM_LAUNCH, str(port), "drive-sim",
                            "--interface", "udp_multicast", "--channel", group, "--vehicle",
                            str(VEHICLE), "--duration", "60", "--status-period", "100"],
                           cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           text=True))
        with contextlib.suppress(OSError, AttributeError):   # where permitted
            os.sched_setscheduler(procs[0].pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
        log = tmp_path / "program.log"
        with log.open("w") as log_file:
            procs.append(start([
                sys.executable, "-m", "firmware_bridge", "--vehicle", str(VEHICLE),
                "--profile", str(nominal_profile_path(VEHICLE)), "--adc", "ads1256",
                "--interface", "udp_multicast", "--channel", group, "--can-option",
                f"port={port}", "--rt-priority", str(DUT_RT_PRIORITY), "--no-record"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                stderr=log_file, text=True))
        out = tmp_path / "out"
        r = run([sys.executable, "-m", "hil.cli.main", "bench", str(SCENARIO), "--dut",
                 "process", "--stimulus", "dac", "--vehicle", str(VEHICLE), "--limits-scale",
                 "1", "--interface", "udp_multicast", "--channel", group, "--can-option",
                 f"port={port}", "--wheels-lifted", "--no-trace", "--out", str(out)], 120,
                cwd=ROOT, env=env, stdin=subprocess.DEVNULL, text=True)
        program_alive = procs[1].poll() is None
    finally:
        pins.close()
    report = json.loads((out / "report.json").read_text())
    (scn,) = report["scenarios"]
    checks = {c["name"]: c for c in scn["checks"]}
    bad = {n: c["detail"] for n, c in checks.items()
           if c["verdict"] == "fail" and n not in PROCESS_TIMING}
    assert not bad, (bad, r.stderr[-2000:], log.read_text()[-2000:])
    assert r.returncode in (0, 1) and (r.returncode == 0) == (scn["verdict"] == "pass")
    assert report["meta"]["stimulus"] == "dac" and "external" in scn["bench"]["program"]
    assert checks["bench.completed"]["verdict"] == "pass"
    # the bench neither started nor stopped the program: it goes on, on its own driver
    assert program_alive and "bench.stop_sequence.left" not in checks
    assert "ads1256: set up" in log.read_text()


def _bench_config(tmp_path: Path, dac: dict[str, object]) -> Path:
    p = tmp_path / "bench.yaml"
    p.write_text(yaml.safe_dump({"stimulus": {"dac": dac}}))
    return p


@pytest.mark.parametrize(("extra", "why"), [
    (["--stimulus", "dac"], "--stimulus: dac: only with --dut process"),
    (["--dut", "process", "--stimulus", "dac"], "dac: "),   # no spidev / device / shim here
    (["--dut", "process", "--stimulus", "dac", "--bench-config", "SPI"],
     "spi_max_speed_hz: at most 50000000"),
    (["--dut", "process", "--stimulus", "dac", "--bench-config", "CODES"],
     "code_min: must be below code_max"),
])
def test_bad_combinations_are_refused_in_one_line(
        tmp_path: Path, extra: list[str], why: str, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("QOLO_HIL_PINS", raising=False)
    configs = {"SPI": {"spi_max_speed_hz": 60_000_000}, "CODES": {"code_min": 100,
                                                                 "code_max": 100}}
    extra = [str(_bench_config(tmp_path, configs[x])) if x in configs else x for x in extra]
    code = hil_main(["bench", str(SCENARIO), "--vehicle", str(VEHICLE), "--limits-scale", "1",
                     "--interface", "virtual", "--channel", "dac-refusal", "--wheels-lifted",
                     "--out", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and why in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_a_pin_fault_scenario_is_refused_against_an_external_program(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = hil_main(["bench", str(ROOT / "scenarios" / "pins" / "pin_open.yaml"), "--vehicle",
                     str(VEHICLE), "--limits-scale", "1", "--dut", "process", "--stimulus",
                     "dac", "--interface", "virtual", "--channel", "dac-refusal",
                     "--wheels-lifted", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "set in the emulated chain" in err, err
