"""The ``rogue_sender`` fault: another node commands our drives from its own bus handle.

On both drive protocols the controller latches ``can_foreign_command`` (id, data,
time) on the motion tick that polls the first foreign frame and stops as for a drive
fault; a flood at full bus rate is counted, not a traceback; a bad rogue frame in a
scenario is one line, exit 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.cli.main import main

REPO = Path(__file__).resolve().parents[3]


def _run(scn: Path, out: Path) -> dict:  # type: ignore[type-arg]
    assert main(["run", str(scn), "--out", str(out), "-q", "--no-trace", "--can-log",
                 "none"]) == 0
    return json.loads((out / "report.json").read_text())["scenarios"][0]  # type: ignore[no-any-return]


@pytest.mark.parametrize(("scn", "cob"), [("faults/rogue_sender.yaml", 0x00D),
                                          ("cia402/faults/rogue_sender.yaml", 0x201),
                                          ("faults/rogue_flood.yaml", 0x00D)])
def test_a_foreign_command_latches_its_own_cause_and_stops(scn: str, cob: int,
                                                           tmp_path: Path) -> None:
    rep = _run(REPO / "scenarios" / scn, tmp_path / "out")
    checks = {c["name"]: c for c in rep["checks"]}
    assert rep["verdict"] == "pass", [c for c in rep["checks"] if c["verdict"] != "pass"]
    (fault,) = rep["faults"]
    cause = fault["cause"]
    assert cause["kind"] == "can_foreign_command" and cause["value"] == cob
    assert f"id 0x{cob:03X} data" in cause["detail"] and "t = 4.000000 s" in cause["detail"]
    assert checks["watchdog.reaction"]["value"] <= 0.004  # within two motion ticks
    assert checks["stop.fault"]["verdict"] == "pass"
    assert 0.0 < checks["stop.distance"]["value"] <= checks["stop.distance"]["bound"]


@pytest.mark.parametrize(("frame", "match"), [
    ("{id: 0x800, data: ''}", "id"),
    ("{id: 0x00D, data: '0011223344556677 88'}", "0 to 8 bytes"),
    ("{id: 0x00D, data: 'zz'}", "data"),
])
def test_a_bad_rogue_frame_is_one_line_exit_2(frame: str, match: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    text = (REPO / "scenarios" / "faults" / "rogue_sender.yaml").read_text()
    text = text.replace('frames: [{id: 0x00D, data: "00002041 00000000"}]', f"frames: [{frame}]")
    scn = tmp_path / "bad.yaml"
    scn.write_text(text)
    assert main(["run", str(scn), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0] and match in err[0], err
    assert "Traceback" not in err[0]
