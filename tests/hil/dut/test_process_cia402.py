"""``hil run --dut process`` on a CiA 402 vehicle: ``qolo-controller`` as its own process
on udp_multicast with the CiA 402 drive simulator, observed on the bus only (its RPDO1
target velocities and the drives' TPDO1), runs a shipped scenario and meets it."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any, NamedTuple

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
#: one short scenario that drives, faults and stops (6 s): commands, feedback, status
SCENARIO = REPO / "scenarios" / "cia402" / "faults" / "drive_emcy_mid_run.yaml"


class ProcessRun(NamedTuple):
    stderr: str
    returncode: int
    report: dict[str, Any]
    scenario: dict[str, Any]
    verdicts: dict[str, str]
    failed: dict[str, str]
    folder: Path


def _run_process(scenario: Path, out: Path, group_tag: int) -> ProcessRun:
    """``hil run --dut process`` of one scenario (skipped where udp_multicast is not);
    a run that fails other than on timing while the host stalled is run once more, into
    ``<out>_rerun`` (tests/support/host_stall.py), and that run is the one given."""
    why = udp_multicast_unusable(unique_udp_group(group_tag))
    if why is not None:
        pytest.skip(f"udp_multicast unusable: {why}")

    def attempt(n: int) -> ProcessRun:
        to = out if n == 0 else out.with_name(out.name + "_rerun")
        r = run([sys.executable, "-m", "hil.cli.main", "run", "--dut", "process",
                 str(scenario), "--out", str(to), "-q"], 300, cwd=REPO, text=True)
        report = json.loads((to / "report.json").read_text())
        (s,) = report["scenarios"]
        return ProcessRun(r.stderr, r.returncode, report, s,
                          {c["name"]: c["verdict"] for c in s["checks"]},
                          {c["name"]: c["detail"] for c in s["checks"]
                           if c["verdict"] == "fail"},
                          to / s["name"])

    return rerun_if_stalled(attempt, lambda p: set(p.failed) <= PROCESS_TIMING,
                            f"hil run --dut process {scenario.name}")


@pytest.mark.slow
def test_a_cia402_scenario_runs_and_passes_in_process_mode(tmp_path: Path) -> None:
    p = _run_process(SCENARIO, tmp_path / "out", 0x26)
    report, s, verdicts, failed = p.report, p.scenario, p.verdicts, p.failed
    # the loop's timing as the bus shows it depends on this machine's load: reported
    assert set(failed) <= PROCESS_TIMING, (failed, p.stderr[-2000:])
    assert p.returncode == (1 if failed else 0), p.stderr[-2000:]
    assert report["meta"]["dut"] == "process" and s["metrics"]["dut"]["exit_code"] == 0
    # the integer rpm on the wire is within the limits' rounding; every tick has its RPDOs
    for name in ("speed.v_max", "accel.v", "accel.omega", "cycle.frames", "stop.fault"):
        assert verdicts[name] == "pass", name
    assert all(v == "pass" for k, v in verdicts.items() if k.startswith("expect:")), verdicts
    with (p.folder / "signals.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    cmd = np.array([float(x["wheel_left_cmd_radps"]) for x in rows])
    meas = np.array([float(x["wheel_left_meas_radps"]) for x in rows])
    frames = np.array([float(x["cmd_frames_left"]) for x in rows])
    # commands from the RPDO1, feedback from the simulator's TPDO1, both in wheel rad/s
    assert cmd.max() > 5.0 and meas.max() > 5.0 and (frames == 1).sum() > len(rows) // 2


@pytest.mark.slow
def test_a_silent_drive_stops_the_pose_as_its_simulated_wheel_does(tmp_path: Path) -> None:
    # the right drive goes silent at 4 s: the bus holds its last feedback (a turning
    # wheel), but the bench simulates it, so the pose integrates the wheel itself (as
    # in-process) and the controlled stop's distance is judged on where the vehicle went
    p = _run_process(REPO / "scenarios" / "cia402" / "faults" / "drive_silent.yaml",
                     tmp_path / "out", 0x27)
    assert set(p.failed) <= PROCESS_TIMING, (p.failed, p.stderr[-2000:])
    assert p.verdicts["stop.distance"] == "pass"
    with (p.folder / "signals.csv").open() as fh:
        rows = [{k: float(x[k]) for k in ("t_s", "x_m", "wheel_right_meas_radps")}
                for x in csv.DictReader(fh)]
    late = [x for x in rows if x["t_s"] >= 5.0]
    assert late, "no observed tick after 5 s"
    # the bus shows the silent drive's last feedback, held: a wheel still turning
    assert min(abs(x["wheel_right_meas_radps"]) for x in late) > 1.0
    # the pose from the simulated wheels (the left stopped, the silent right one slowing
    # down as in-process): a few cm in the last second, where the held feedback would
    # have driven the pose on at half that wheel's speed (about 0.5 m/s)
    assert max(x["x_m"] for x in late) - min(x["x_m"] for x in late) < 0.1
