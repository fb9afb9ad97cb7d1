"""``qolo-controller calibrate`` end to end on the bench: the program as its own process,
the drives simulated, a rider who follows the prompts it reads from the bus
(Qolo_Prompt) and answers through the injection port. The profile it writes equals
``hil calibrate`` on the recordings it kept beside it; an interrupted session writes
no profile and says why."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from firmware_bridge.can.prompt import CalStep
from firmware_bridge.config import load_profile, load_vehicle
from hil.cli.main import main as hil_main
from hil.field.calibration_bench import calibrate_on_bench
from tests.support.calibration_vehicle import short_session_vehicle
from tests.support.processes import start

pytestmark = pytest.mark.wallclock

STEPS = [CalStep.WAIT_DRIVES, CalStep.STAND_RELAXED, CalStep.NEUTRAL, CalStep.SWEEP,
         CalStep.COMPUTING]


def _messages(log: str) -> list[str]:
    out = []
    for ln in log.splitlines():
        try:
            out.append(json.loads(ln)["message"])
        except (ValueError, KeyError):
            out.append(ln)
    return out


def test_the_bench_rider_calibrates_the_program_as_hil_calibrate_does(tmp_path: Path) -> None:
    vpath = short_session_vehicle(tmp_path)
    out = tmp_path / "alice.yaml"
    res = calibrate_on_bench(vpath, out, rider="p2", seed=4, record_dir=tmp_path / "rec",
                             timeout_s=180.0, popen=start)
    msgs = _messages(res.log)
    assert res.exit_code == 0, msgs[-8:]
    assert res.steps == STEPS and not res.timed_out
    assert any(m.startswith("calibrated rider 'alice'") for m in msgs)
    assert any("WAIT_NEUTRAL -> CALIBRATING" in m for m in msgs)
    vehicle = load_vehicle(vpath)
    mine = load_profile(out, vehicle)
    ref = tmp_path / "ref.yaml"
    assert hil_main(["calibrate", "--vehicle", str(vpath), "--neutral",
                     str(tmp_path / "alice.neutral.csv"), "--sweep",
                     str(tmp_path / "alice.sweep.csv"), "--out", str(ref),
                     "--rider", "alice"]) == 0
    theirs = load_profile(ref, vehicle)
    for key in ("zero_offset", "alpha", "beta", "posture_cop", "p_max", "rider", "vehicle"):
        assert getattr(mine, key) == getattr(theirs, key), key
    assert mine.alpha != [1.0] * 5  # a real rider's gains, not the nominal ones
    assert list((tmp_path / "rec").glob("*.mcap"))  # the session is on the flight recording


def test_an_interrupted_session_writes_no_profile_and_says_why(tmp_path: Path) -> None:
    vpath = short_session_vehicle(tmp_path)
    out = tmp_path / "bob.yaml"
    out.write_text("# the previous profile\n")
    res = calibrate_on_bench(vpath, out, rider="p2", seed=5, timeout_s=120.0,
                             interrupt_at=CalStep.SWEEP, popen=start)
    msgs = _messages(res.log)
    assert res.exit_code == 1, msgs[-8:]
    assert out.read_text() == "# the previous profile\n"
    assert not (tmp_path / "bob.neutral.csv").exists()
    assert any("calibration failed: interrupted" in m and "no profile written" in m
               for m in msgs), msgs[-6:]
