"""A frozen controller (``dut_freeze``: SIGSTOP, then SIGCONT), judged from the bus:
the drives' own watchdogs stop the wheels within their bound, and the program
latches ``controller_stalled`` on resume (``dut.freeze``). In-process it is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.cli.main import main
from hil.dut.process.freeze import RESUME_CAUSES

REPO = Path(__file__).resolve().parents[3]
SCN = REPO / "scenarios" / "process" / "freeze_driving.yaml"


@pytest.mark.wallclock  # a real qolo-controller process, frozen for 2.5 s
def test_a_frozen_controller_is_stopped_by_the_drives_and_latches_on_resume(
        tmp_path: Path) -> None:
    out = tmp_path / "out"
    main(["run", "--dut", "process", str(SCN), "--out", str(out), "-q", "--no-trace",
          "--can-log", "none"])
    rep = json.loads((out / "report.json").read_text())["scenarios"][0]
    checks = {c["name"]: c for c in rep["checks"]}
    frz = checks["dut.freeze"]
    assert frz["verdict"] == "pass", frz
    # the first step after the SIGCONT sees the gap; a SIGSTOP that fell inside a step
    # resumes that step past its stall check, and it latches the stopped drives' cause
    first = rep["faults"][0]["cause"]["kind"]
    assert first in {k.name.lower() for k in RESUME_CAUSES}, rep["faults"]
    assert f"{first}" in frz["detail"] and " latched " in frz["detail"]
    assert 0.0 < frz["value"] <= frz["bound"]  # time to standstill from the freeze
    dut = rep["metrics"]["dut"]
    assert dut["frozen_t_s"] == pytest.approx(3.5, abs=0.05)
    assert dut["resumed_t_s"] == pytest.approx(6.0, abs=0.05)
    assert dut["drives_idle_t_s"] - dut["frozen_t_s"] <= 0.1 + 0.004 + 0.004
    assert len(rep["faults"]) == 1   # one latch, held to the end


def test_dut_freeze_in_process_is_an_error_naming_the_fault(tmp_path: Path) -> None:
    # as dut_kill_s: the scenario's run is an error, nothing is frozen
    scn = tmp_path / "freeze.yaml"
    scn.write_text(SCN.read_text().replace("vehicles/qolo_process.yaml", "qolo"))
    assert main(["run", str(scn), "--out", str(tmp_path / "o"), "-q"]) == 1
    rep = json.loads((tmp_path / "o" / "report.json").read_text())["scenarios"][0]
    assert rep["verdict"] == "error"
    assert "faults[0].kind" in rep["error"] and "only with hil run --dut process" in rep["error"]
