"""``hil study``: bad input, and cells of the table recomputed from the traces.

A small study (2 riders × 2 sessions × 2 interfaces × 1 circuit) runs through
the CLI; the session-1 torso cells of T, J and F are then recomputed from each
run's own signals.csv (the finish crossing from the recorded pose, J and F by
the paper's formulas written out here over a 20 Hz sample-and-hold of the
recorded command and input), not from the rows' numbers.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.config import load_profile, load_vehicle
from hil.checks.lap import course_outcome
from hil.cli.main import main
from hil.record.signals import Signals
from hil.sim.course import build_course, course_spec
from hil.study.figure8 import summarise, wilcoxon
from hil.study.protocol import PAPER


@pytest.mark.parametrize(("args", "match"), [
    (["oval"], "unknown course"),
    (["figure8", "--circuits", "0"], "--circuits"),
    (["figure8", "--sessions", "3"], "--sessions"),
    (["figure8", "--interfaces", "torso,mouse"], "unknown interface"),
    (["figure8", "--riders", "p1,zz"], "unknown rider"),
    (["figure8", "-j", "0"], "-j"),
    (["figure8", "--metric-rate-hz", "0"], "--metric-rate-hz"),
    (["figure8", "--fitted", "/nonexistent/fitted.yaml"], "file not found"),
    (["sensitivity", "--delta", "1.5"], "--delta"),
    (["fit", "--max-evals", "0"], "--max-evals"),
])
def test_bad_input_is_one_line_and_exit_2(args: list[str], match: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["study", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "o" / "study.json").exists()


def test_wilcoxon_is_scipys_signed_rank() -> None:
    a = [30.1, 28.4, 35.0, 27.7, 31.2, 29.9, 33.3, 26.0]
    b = [21.0, 20.2, 24.4, 19.9, 22.8, 20.0, 23.1, 19.5]
    r = wilcoxon(a, b)
    assert r["n"] == 8 and r["statistic"] == 0.0
    assert r["p_value"] == pytest.approx(2 / 2**8)  # all 8 differences one sign, exact test


def _hold(t: np.ndarray, x: np.ndarray, t0: float, tf: float, rate: float) -> np.ndarray:
    ts = t0 + np.arange(int(np.floor((tf - t0) * rate + 1e-9)) + 1) / rate
    return x[np.searchsorted(t, ts + 1e-12, side="right") - 1]


def _recompute(cols: dict[str, np.ndarray], p_max: float, t0: float, tf: float
               ) -> tuple[float, float]:
    t = np.asarray(cols["t_s"])
    v = _hold(t, np.asarray(cols["v_cmd_mps"]), t0, tf, 20.0)
    w = _hold(t, np.asarray(cols["omega_cmd_radps"]), t0, tf, 20.0)
    n, T = v.size, tf - t0
    j = float(np.hypot(np.diff(v) * 20.0, np.diff(w) * 20.0).sum() / (T * n))
    lam = np.stack([np.clip((_hold(t, np.asarray(cols["cop"]), t0, tf, 20.0) + 1) / 2, 0, 1),
                    np.clip(_hold(t, np.asarray(cols["pressure"]), t0, tf, 20.0) / p_max,
                            0, 1)], axis=1)
    f = float((1.0 - np.abs(np.diff(lam, axis=0)).max(axis=1)).sum() / n)
    return j, 100.0 * f


@pytest.mark.slow
def test_cells_of_the_table_are_recomputed_from_the_traces(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    rc = main(["study", "figure8", "--riders", "p1,p6", "--circuits", "1", "--seed", "7",
               "-j", "2", "-q", "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0
    doc = json.loads((out / "study.json").read_text())
    assert doc["metric_rate_hz"] == 20.0 and doc["paper"]["1"]["torso"]["T"] == list(
        PAPER[1]["torso"]["T"])  # beside, not used
    for png in ("paths_torso.png", "metrics_session1.png", "metrics_session2.png",
                "learning.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    course = build_course(course_spec(doc["course"]))
    vehicle = load_vehicle("qolo")
    got: dict[str, list[float]] = {"T": [], "J": [], "F": []}
    for run in doc["runs"]:
        # each run's longest stopping distance (stop.distance) is among its metrics
        d = run["stop_distance_m"]
        assert d is None or 0.0 <= d <= run["stop_distance_bound_m"]
        if run["interface"] != "torso" or run["session"] != 1:
            continue
        cols = Signals.read_csv(run["signals"]).columns
        outcome = course_outcome(course, cols)
        assert outcome is not None and outcome.t_start_s is not None
        tf = outcome.gate_times_s["finish"]
        assert tf is not None
        p_max = load_profile(Path(run["signals"]).parent / "profile.yaml", vehicle).p_max
        j, f = _recompute(cols, p_max, outcome.t_start_s, tf)
        got["T"].append(tf - outcome.t_start_s)
        got["J"].append(j)
        got["F"].append(f)
    cell = doc["table"]["1"]["torso"]
    assert cell["T"]["n_riders"] == len(got["T"]) == 2
    for m in ("T", "J", "F"):
        # signals.csv holds the floats as text (about 10 significant digits)
        assert cell[m]["mean"] == pytest.approx(statistics.fmean(got[m]), rel=1e-6)
        assert cell[m]["sd"] == pytest.approx(statistics.stdev(got[m]), rel=1e-5, abs=1e-9)
    assert f"{cell['T']['mean']:.2f} ± {cell['T']['sd']:.2f}" in printed
    again = summarise(doc["circuits"], doc["sessions"], doc["interfaces"])["table"]
    assert json.loads(json.dumps(again)) == doc["table"]


def test_the_documented_table_is_what_the_study_prints_from_its_summary() -> None:
    """docs/study/table.txt, byte for byte, from docs/study/summary.json's figures."""
    from hil.study.figure8 import documented_table

    repo = Path(__file__).resolve().parents[3]
    doc = json.loads((repo / "docs" / "study" / "summary.json").read_text(encoding="utf-8"))
    assert documented_table(doc) == (repo / "docs" / "study" / "table.txt").read_text(
        encoding="utf-8")
    again = summarise(doc["circuits"], doc["sessions"], doc["interfaces"])
    assert json.loads(json.dumps(again["table"])) == doc["table"]  # the figures are the rows'


def test_a_runs_row_carries_its_longest_stopping_distance() -> None:
    from hil.outputs.report import ScenarioResult
    from hil.record.results import CheckResult
    from hil.study.execute import stop_distance_fields

    res = ScenarioResult.from_checks("r", "r.yaml", [
        CheckResult("stop.fault", "pass", "ok", 1.0, 0.2, 0.3),
        CheckResult("stop.distance", "pass", "1 stop(s)", 4.0, 0.26, 0.42)])
    assert stop_distance_fields(res) == {"stop_distance_m": 0.26, "stop_distance_bound_m": 0.42}
    none = ScenarioResult.from_checks("r", "r.yaml", [])
    assert stop_distance_fields(none) == {"stop_distance_m": None, "stop_distance_bound_m": None}
