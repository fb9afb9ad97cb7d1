"""``hil sweep``: a grid of cells (riders x vehicle parameters x scenario files), a
table per cell on the console and in report.json, cells judged against the
unmodified vehicle; bad sweep files are one line, exit 2, nothing run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.campaign.sweep import check_parameter, load_sweep
from hil.cli.main import main

REPO = Path(__file__).resolve().parents[3]
FORWARD = REPO / "scenarios" / "postures" / "forward.yaml"
LEAN = REPO / "scenarios" / "interlock" / "lean_at_power_up.yaml"
#: the shipped start-interlock hold (s), restated; a sweep cell that cuts it must fail
HOLD_S = 1.0


def _sweep(tmp: Path, body: str) -> Path:
    p = tmp / "sweep.yaml"
    p.write_text(f"scenarios: [{FORWARD}, {LEAN}]\n" + body, encoding="utf-8")
    return p


def test_grid_of_cells_with_a_table_per_cell(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    sweep = _sweep(tmp_path, f"riders: [nominal, p3]\nvehicle:\n"
                   f"  safety.neutral_hold_s: [0.1, {HOLD_S}]\n")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "-q", "--out", str(out)]) == 1
    console = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    cells = rep["cells"]
    assert [c["cell"] for c in cells] == ["c000", "c001", "c002", "c003"]
    assert len(rep["scenarios"]) == 8 and all(c["planned"] == c["runs"] == 2 for c in cells)
    by_name = {s["name"]: s for s in rep["scenarios"]}
    for c in cells:
        assert c["cell"] in console
        assert c["values"]["rider"] in ("nominal", "p3")
        cut = c["values"]["safety.neutral_hold_s"] < HOLD_S
        lean = by_name[f"lean_at_power_up[{c['cell']}]"]
        assert lean["suite_passed"] == (not cut), c  # a shorter interlock hold is caught
        assert not c["ok"] if cut else c["ok"] == all(
            by_name[n]["suite_passed"] for n in c["scenarios"])
        assert c["metrics"]["max_abs_v_mps"] > 0
    assert "4 cells" in console
    # the derived scenario carries the cell's vehicle and the judge
    derived = next((out / "cells" / "c000").glob("lean_at_power_up.yaml")).read_text()
    assert "checks_vehicle: qolo" in derived and "rider: nominal" in derived


@pytest.mark.parametrize("body,fragment", [
    ("vehicle:\n  limits.a_maxx_mps2: [1.0]\n", "vehicle.limits.a_maxx_mps2"),
    ("vehicle:\n  limits: [1.0]\n", "section"),
    ("vehicle:\n  limits.a_max_mps2: []\n", "empty axis"),
    ("riders: []\n", "riders"),
    ("riders: [p42]\n", "p42"),
    ("profiles: [nope.yaml]\n", "profiles[0]"),
    ("speed: 3\n", "speed"),
    ("vehicle:\n  limits.a_max_mps2: [-1.0]\n", "a_max_mps2"),
    # the drive protocol's load-time checks too: status frames every 2 ms overload the bus
    ("vehicle:\n  status.period_ns: [2000000]\n", "status.period_ns: the bus load"),
])
def test_bad_sweep_file_is_one_line_exit_2_nothing_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, fragment: str) -> None:
    sweep = _sweep(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and fragment in err and "Traceback" not in err, err
    assert str(sweep) in err
    assert not (out / "report.json").exists()


def test_parameters_are_checked_against_the_vehicle_model() -> None:
    check_parameter("intent.k1_mps_per_unit")
    check_parameter("drive.command_watchdog_s")
    check_parameter("drive.encoder_period_s")     # an ODrive key
    check_parameter("drive.sdo_timeout_s")        # a CiA 402 key
    for bad in ("intent", "intent.k3", "nope", "limits.v_max_mps.x", "drive.nope",
                "drive.node_ids"):
        with pytest.raises(ValueError):
            check_parameter(bad)


def test_no_axis_is_one_cell(tmp_path: Path) -> None:
    _, scenarios, cells = load_sweep(_sweep(tmp_path, ""))
    assert len(cells) == 1 and len(scenarios) == 2


def test_the_cells_table_as_text() -> None:
    from hil.campaign.sweep import CellRow, cells_line, cells_table
    from hil.outputs.tables import render_text

    rows: list[CellRow] = [
        {"cell": "c000", "values": {"rider": "nominal", "safety.neutral_hold_s": 0.1},
         "planned": 2, "runs": 2, "passed": 1, "failed": 1, "ok": False,
         "metrics": {"completion_time_s": 12.345, "max_abs_v_mps": 0.91,
                     "max_abs_omega_radps": None, "distance_m": None},
         "first_failure": "lean_at_power_up[c000]: interlock.start", "scenarios": []},
        {"cell": "c001", "values": {}, "planned": 2, "runs": 2, "passed": 2, "failed": 0,
         "ok": True, "metrics": {"completion_time_s": None, "max_abs_v_mps": 1.5,
                                 "max_abs_omega_radps": None, "distance_m": None},
         "first_failure": "", "scenarios": []}]
    assert render_text(cells_table(rows)) == (
        "cell  values                                    runs  passed  failed  verdict"
        "  mean completion_time_s  max max_abs_v_mps  first failure\n"
        "----  ----------------------------------------  ----  ------  ------  -------"
        "  ----------------------  -----------------  ---------------------------------------\n"
        "c000  rider=nominal, safety.neutral_hold_s=0.1  2/2   1       1       NOT OK "
        "  12.3                    0.91               lean_at_power_up[c000]: interlock.start\n"
        "c001  -                                         2/2   2       0       ok     "
        "  -                       1.5")
    assert cells_line(rows) == "2 cells: 1 ok, 1 not ok"


@pytest.mark.parametrize("path", sorted((REPO / "sweeps").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_sweep_files_load(path: Path) -> None:
    """Every shipped sweep file (the documented sweeps) is valid: its scenarios exist,
    its axes are known keys, it has cells."""
    sw, scenarios, cells = load_sweep(path)
    assert scenarios and cells and sw.description


def test_shipped_gains_sweep_fails_the_slow_stop(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """sweeps/gains.yaml, as its description says: a lower a_max fails stop.release
    against the shipped vehicle (judge: base), the shipped values pass it."""
    out = tmp_path / "out"
    main(["sweep", str(REPO / "sweeps" / "gains.yaml"), "--out", str(out), "-q", "-j", "2"])
    report = json.loads((out / "report.json").read_text())
    assert len(report["cells"]) == 8
    verdicts = {r["name"]: {c["name"]: c["verdict"] for c in r["checks"]}
                for r in report["scenarios"]}
    for cell in report["cells"]:
        slow = cell["values"]["limits.a_max_mps2"] < 1.5
        assert (verdicts[f"forward[{cell['cell']}]"]["stop.release"] == "fail") == slow, cell
