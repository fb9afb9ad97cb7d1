"""``hil run --dut process`` on a CiA 402 vehicle: ``qolo-controller`` as its own process
on udp_multicast with the CiA 402 drive simulator, observed on the bus only (its RPDO1
target velocities and the drives' TPDO1), runs a shipped scenario and meets it."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.support.can_env import udp_multicast_unusable, unique_udp_group
from tests.support.processes import run

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

REPO = Path(__file__).resolve().parents[3]
#: one short scenario that drives, faults and stops (6 s): commands, feedback, status
SCENARIO = REPO / "scenarios" / "cia402" / "faults" / "drive_emcy_mid_run.yaml"
#: judged from the bus, machine-dependent (hil/checks/observed_cycle.py): reported, not required
TIMING = {"cycle.jitter", "latency.sample_to_command"}


@pytest.mark.slow
def test_a_cia402_scenario_runs_and_passes_in_process_mode(tmp_path: Path) -> None:
    why = udp_multicast_unusable(unique_udp_group(0x26))
    if why is not None:
        pytest.skip(f"udp_multicast unusable: {why}")
    out = tmp_path / "out"
    r = run([sys.executable, "-m", "hil.cli.main", "run", "--dut", "process", str(SCENARIO),
             "--out", str(out), "-q"], 300, cwd=REPO, text=True)
    report = json.loads((out / "report.json").read_text())
    (s,) = report["scenarios"]
    verdicts = {c["name"]: c["verdict"] for c in s["checks"]}
    failed = {c["name"]: c["detail"] for c in s["checks"] if c["verdict"] == "fail"}
    # the loop's timing as the bus shows it depends on this machine's load: reported
    assert set(failed) <= TIMING, (failed, r.stderr[-2000:])
    assert r.returncode == (1 if failed else 0), r.stderr[-2000:]
    assert report["meta"]["dut"] == "process" and s["metrics"]["dut"]["exit_code"] == 0
    # the integer rpm on the wire is within the limits' rounding; every tick has its RPDOs
    for name in ("speed.v_max", "accel.v", "accel.omega", "cycle.frames", "stop.fault"):
        assert verdicts[name] == "pass", name
    assert all(v == "pass" for k, v in verdicts.items() if k.startswith("expect:")), verdicts
    with (out / s["name"] / "signals.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    cmd = np.array([float(x["wheel_left_cmd_radps"]) for x in rows])
    meas = np.array([float(x["wheel_left_meas_radps"]) for x in rows])
    frames = np.array([float(x["cmd_frames_left"]) for x in rows])
    # commands from the RPDO1, feedback from the simulator's TPDO1, both in wheel rad/s
    assert cmd.max() > 5.0 and meas.max() > 5.0 and (frames == 1).sum() > len(rows) // 2
