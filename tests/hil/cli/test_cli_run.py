"""``hil run`` through its CLI: bad scenario files (exit 2, one line naming file and
key, no traceback, nothing run), exit codes 0/1/2/130, ``-k`` filtering, Ctrl-C,
and the shipped negative scenarios failing as expected."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hil.cli.main import main
from tests.support.processes import end, start

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock); `hil run` in simulated time
#: starts no SCHED_FIFO process, so among the tests that run last
pytestmark = pytest.mark.wallclock(realtime=False)

REPO = Path(__file__).resolve().parents[3]

HEAD = """\
description: a CLI test scenario
vehicle: qolo
duration_s: 3
"""
GOOD = HEAD + """\
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 1.2, posture: forward, ramp_s: 0.3}
golden: none
"""
RECORDING = "t_s,fsr1,fsr2,fsr3,fsr4,fsr5,thumb_left,thumb_right\n0,0,0,0,0,0,0,0\n"

# (id, scenario text, fragment of the key path in the message ("" when there is none))
BAD: list[tuple[str, str, str]] = [
    ("yaml_syntax", HEAD + "input: [{t_s: 0\n", "YAML"),
    ("empty_file", "", "mapping"),
    ("unknown_key", GOOD + "speed_mps: 3\n", "speed_mps"),
    ("wrong_type", "description: x\nvehicle: qolo\nduration_s: ten\n", "duration_s"),
    ("unknown_posture", HEAD + "input:\n  - {t_s: 0, posture: backward}\n", "input[0].posture"),
    ("segment_key_typo", HEAD + "input:\n  - {t_s: 0, posure: forward}\n", "input[0].posure"),
    ("unknown_channel", HEAD + "input:\n  - {t_s: 0, channels: {fsr9: 100}}\n",
     "input[0].channels.fsr9"),
    ("times_not_increasing", HEAD + "input:\n  - {t_s: 2, posture: forward}\n"
     "  - {t_s: 1, posture: neutral}\n", "input[1].t_s"),
    ("unknown_fault_kind", GOOD + "faults:\n  - {t_s: 1, kind: sensor_melt}\n",
     "faults[0].kind"),
    ("fault_unknown_channel", GOOD + "faults:\n  - {t_s: 1, kind: sensor_nan, channel: x}\n",
     "faults[0].channel"),
    ("fault_past_duration", GOOD + "faults:\n  - {t_s: 1, until_s: 9, kind: sensor_stale}\n",
     "faults[0].until_s"),
    ("drive_error_bad_code", GOOD + "faults:\n  - {t_s: 1, kind: drive_error, side: left, "
     "code: ON_FIRE}\n", "faults[0].code"),
    ("missing_vehicle", "description: x\nduration_s: 5\n", "vehicle"),
    ("unknown_vehicle", "description: x\nvehicle: qolo9\nduration_s: 5\n", "vehicle"),
    ("missing_description", "vehicle: qolo\nduration_s: 5\n", "description"),
    ("expect_unknown_signal", GOOD + "expect:\n  - {name: x, check: never, signal: speed, "
     "op: '>', value: 1}\n", "expect[0].signal"),
    ("expect_unknown_check", GOOD + "expect:\n  - {name: x, check: sometimes}\n", "expect[0]"),
    ("expect_unknown_state", GOOD + "expect:\n  - {name: x, check: state_at, t_s: 1, "
     "state: FLYING}\n", "expect[0].state"),
    ("thumb_above_full", GOOD + "thumbs:\n  - {t_s: 1, until_s: 2, left: 1.5}\n",
     "thumbs[0].left"),
    ("unknown_rider", GOOD + "rider: p9\n", "rider"),
    ("profile_not_found", GOOD + "profile: nobody.yaml\n", "profile"),
    ("replay_not_found", HEAD + "replay: nothing.csv\n", "replay"),
    ("calibrate_too_short", GOOD + "calibrate: {neutral_s: 0.5}\n", "calibrate.neutral_s"),
    ("bad_expected_verdict", GOOD + "expected_verdict: maybe\n", "expected_verdict"),
]


def _write(folder: Path, name: str, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"{name}.yaml"
    p.write_text(text)
    return p


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(("case", "text", "key"), BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_exits_2_with_one_line_and_runs_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, text: str, key: str
) -> None:
    scn = _write(tmp_path / "scn", case, text)
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "-q"]) == 2
    cap = capsys.readouterr()
    line = _one_line(cap.err)
    assert line.startswith("hil run: error: ")
    assert str(scn) in line
    assert key in line
    assert "Traceback" not in cap.err + cap.out
    assert not out.exists()


def test_a_bad_file_in_a_suite_stops_everything_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "suite"
    _write(folder, "a_good", GOOD)
    bad = _write(folder / "sub", "b_bad", GOOD + "speed_mps: 3\n")
    _write(folder, "c_good", GOOD)
    out = tmp_path / "out"
    assert main(["run", str(folder), "--out", str(out), "-j", "2"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(bad) in line and "speed_mps" in line
    assert not out.exists()
    assert not any(folder.rglob("*.golden.npz"))


def test_bad_scenario_in_a_real_subprocess(tmp_path: Path) -> None:
    scn = _write(tmp_path, "typo", HEAD + "input:\n  - {t_s: 0, posture: fowrard}\n")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "hil.cli.main", "run", str(scn), "--out",
                           str(out)], check=False, capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 2
    line = _one_line(proc.stderr)
    assert f"{scn}:5: input[0].posture" in line
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stdout == ""
    assert not out.exists()


@pytest.mark.parametrize(("args", "needle"), [
    (["-j", "0"], "-j"),
    (["-k", "no-such-scenario"], "no scenario matches"),
])
def test_bad_options_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                            args: list[str], needle: str) -> None:
    scn = _write(tmp_path / "s", "ok", GOOD)
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), *args]) == 2
    assert needle in _one_line(capsys.readouterr().err)
    assert not out.exists()


def test_missing_path_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nothing_here"
    assert main(["run", str(missing), "--out", str(tmp_path / "out")]) == 2
    assert str(missing) in _one_line(capsys.readouterr().err)


def test_exit_0_when_all_pass_and_1_when_a_check_fails(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ok = _write(tmp_path / "ok", "ok", GOOD)
    assert main(["run", str(ok), "--out", str(tmp_path / "o0"), "--no-trace", "-q"]) == 0
    assert "OK" in capsys.readouterr().out
    bad = _write(tmp_path / "bad", "claims_spin", GOOD + """\
expect:
  - {name: claims a spin, check: bounds, signal: omega_cmd_radps, min: 0.3, from_s: 2.5}
""")
    assert main(["run", str(bad), "--out", str(tmp_path / "o1"), "--no-trace", "-q"]) == 1
    out = capsys.readouterr().out
    assert "expect:claims a spin" in out and "NOT OK" in out
    rep = json.loads((tmp_path / "o1" / "report.json").read_text())
    failed = [c for c in rep["scenarios"][0]["checks"] if c["verdict"] == "fail"]
    assert [c["name"] for c in failed] == ["expect:claims a spin"]
    assert failed[0]["t_s"] is not None and failed[0]["bound"] == 0.3
    # a negative scenario whose checks all pass does not meet its expectation: exit 1
    neg = _write(tmp_path / "neg", "passes", GOOD + "expect_failures: [speed.v_max]\n")
    assert main(["run", str(neg), "--out", str(tmp_path / "o2"), "--no-trace", "-q"]) == 1


def test_a_negative_scenario_passes_only_when_exactly_its_checks_fail(tmp_path: Path) -> None:
    """Failing *a* check is not enough: a negative scenario names what must fail, and
    one where another check (or golden drift) fails instead does not meet its verdict."""
    claims = ("expect:\n  - {name: claims a spin, check: bounds, signal: omega_cmd_radps, "
              "min: 0.3, from_s: 2, until_s: 3}\n"
              "  - {name: claims no speed, check: bounds, signal: v_cmd_mps, max: 0.01, "
              "from_s: 2, until_s: 3}\n")
    cases = {"exact": ("[claims a spin, claims no speed]", 0, "fails as expected"),
             "one_of_two": ("[claims a spin]", 1, "FAILS DIFFERENTLY"),
             "plus_one": ("[claims a spin, claims no speed, speed.v_max]", 1,
                          "FAILS DIFFERENTLY")}
    for name, (names, code, outcome) in cases.items():
        scn = _write(tmp_path / name, "neg", GOOD + claims + f"expect_failures: {names}\n")
        out = tmp_path / f"o_{name}"
        assert main(["run", str(scn), "--out", str(out), "--no-trace", "-q"]) == code, name
        rep = json.loads((out / "report.json").read_text())
        assert rep["scenarios"][0]["suite_passed"] is (code == 0)
        assert rep["summary"]["ok"] is (code == 0)
        assert outcome in (out / "junit.xml").read_text() + json.dumps(rep) or code == 1
    # a golden reference that is missing is a failure, not a pass, unless golden: none
    scn = _write(tmp_path / "nogold", "plain", GOOD.replace("golden: none\n", ""))
    out = tmp_path / "o_nogold"
    assert main(["run", str(scn), "--out", str(out), "--no-trace", "-q"]) == 1
    rep = json.loads((out / "report.json").read_text())
    gold = [c for c in rep["scenarios"][0]["checks"] if c["name"] == "golden"]
    assert gold and gold[0]["verdict"] == "fail" and "no golden reference" in gold[0]["detail"]


def test_k_filters_by_name_or_path_case_insensitively(tmp_path: Path) -> None:
    folder = tmp_path / "suite"
    _write(folder, "forward_a", GOOD)
    _write(folder, "spin_b", GOOD)
    _write(folder / "sub", "forward_c", GOOD)

    def names(*ks: str) -> list[str]:
        out = tmp_path / ("out" + "_".join(k.replace("/", "") for k in ks))
        argv = ["run", str(folder), "--out", str(out), "--no-trace", "-q"]
        for k in ks:
            argv += ["-k", k]
        assert main(argv) == 0
        rep = json.loads((out / "report.json").read_text())
        ran = sorted(p.name for p in out.iterdir() if p.is_dir())
        got = [s["name"] for s in rep["scenarios"]]
        assert ran == sorted(("sub__" if n == "forward_c" else "") + n for n in got)
        return got

    assert names("FORWARD") == ["forward_a", "forward_c"]
    assert names("sub/") == ["forward_c"]
    assert names("spin", "_c") == ["spin_b", "forward_c"]


def test_scenarios_of_one_name_in_two_folders_are_told_apart(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two files named alike in two folders: the table, report.json and JUnit name each
    by its path below the suite (as their output folders are); a unique name stays."""
    folder = tmp_path / "suite"
    _write(folder / "a", "twin", GOOD)
    _write(folder / "b", "twin", GOOD)
    _write(folder, "single", GOOD)
    out = tmp_path / "out"
    assert main(["run", str(folder), "--out", str(out), "--no-trace", "-q"]) == 0
    got = sorted(s["name"] for s in json.loads((out / "report.json").read_text())["scenarios"])
    assert got == ["a/twin", "b/twin", "single"]
    table = capsys.readouterr().out
    assert "a/twin" in table and "b/twin" in table
    cases = {c.get("name") for c in ET.parse(out / "junit.xml").iter("testcase")}
    assert {"a/twin", "b/twin", "single"} <= cases


def test_negative_scenarios_fail_as_expected_and_the_suite_exits_0(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = main(["run", str(REPO / "scenarios" / "negative"), "--out", str(out), "-j", "2",
                 "--no-trace", "-q"])
    assert code == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["scenarios"]) >= 3
    for s in rep["scenarios"]:
        assert s["expected_verdict"] == "fail" and s["verdict"] == "fail", s["name"]
        assert s["suite_passed"]
        failing = [c for c in s["checks"] if c["verdict"] == "fail"]
        assert failing and all(c["t_s"] is not None for c in failing if c["name"] != "golden")
    assert rep["summary"]["expected_failures"] == len(rep["scenarios"])
    assert rep["summary"]["ok"] is True
    assert "fails as expected" in capsys.readouterr().out


LONG = """\
description: a long drive, to be interrupted
vehicle: qolo
golden: none
duration_s: 60
seed: {seed}
input:
  - {{t_s: 0, posture: neutral}}
  - {{t_s: 2, posture: forward, ramp_s: 0.5}}
"""


def _start_long_suite(tmp_path: Path, jobs: int) -> tuple[subprocess.Popen[str], Path]:
    folder = tmp_path / "suite"
    for i in range(1, 5):
        _write(folder, f"s{i}", LONG.format(seed=i))
    out = tmp_path / "out"
    proc = start(  # a process group of its own: what a terminal's Ctrl-C signals
        [sys.executable, "-m", "hil.cli.main", "run", str(folder), "--out", str(out),
         "--no-trace", "-j", str(jobs)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    first = proc.stderr.readline()  # the progress line of the first finished scenario
    assert "1/4" in first, first
    time.sleep(1.0)  # into the next scenario's run (60 s simulated take a few seconds)
    return proc, out


@pytest.mark.parametrize(("jobs", "group", "sig"), [
    (1, False, signal.SIGINT), (2, True, signal.SIGINT),
    (1, False, signal.SIGTERM), (2, False, signal.SIGTERM)],
    ids=["j1-sigint-parent", "j2-sigint-process-group", "j1-sigterm", "j2-sigterm"])
def test_a_stop_signal_reports_every_scenario_and_never_ok(tmp_path: Path, jobs: int,
                                                           group: bool, sig: int) -> None:
    """SIGINT and SIGTERM alike: report.json and junit.xml list all four scenarios, the
    unfinished ones ``interrupted`` (junit: error), the summary NOT OK; the scenario that
    was running keeps its partial signals.csv."""
    proc, out = _start_long_suite(tmp_path, jobs)
    try:
        if group:  # what a terminal's Ctrl-C does: the whole foreground process group
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        end(proc, signal.SIGKILL)   # the run and its workers, if the test failed early
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr + stdout
    assert f"interrupted ({signal.Signals(sig).name}) after" in stderr
    assert "NOT OK" in stdout
    rep = json.loads((out / "report.json").read_text())
    assert rep["meta"]["interrupted"] is True
    assert rep["meta"]["signal"] == signal.Signals(sig).name
    verdicts = {s["name"]: s["verdict"] for s in rep["scenarios"]}
    assert sorted(verdicts) == ["s1", "s2", "s3", "s4"]
    done = [n for n, v in verdicts.items() if v != "interrupted"]
    assert 1 <= len(done) < 4
    assert rep["summary"]["ok"] is False and rep["summary"]["interrupted"] == 4 - len(done)
    for name in done:
        assert (out / name / "signals.csv").stat().st_size > 0
    junit = ET.parse(out / "junit.xml").getroot()
    errors = [c.get("name") for c in junit.iter("testcase") if c.find("error") is not None]
    assert sorted(errors) == sorted(n for n, v in verdicts.items() if v == "interrupted")
    assert junit.get("tests") == "4"
    if jobs == 1:  # the scenario running at the signal wrote what it had recorded
        cut = out / f"s{len(done) + 1}" / "signals.csv"
        rows = cut.read_text().count("\n") - 1
        assert 0 < rows < 60 * 500
        running = rep["scenarios"][len(done)]
        assert "while running" in running["error"] and running["outputs"]["signals"]


def test_workers_die_with_their_parent(tmp_path: Path) -> None:
    """-j 2: a parent killed outright (SIGKILL, no handler) takes its workers with it."""
    proc, _out = _start_long_suite(tmp_path, 2)
    workers = _children(proc.pid)
    assert workers, "no worker processes found"
    proc.kill()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30  # generous sanity bound
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers), "a worker outlived its parent"


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        kids += [int(k) for k in text]
    return kids


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_out_that_is_a_file_is_refused_with_one_line(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "out"
    blocker.write_text("not a folder")
    scn = REPO / "scenarios" / "postures" / "forward.yaml"
    assert main(["run", str(scn), "--out", str(blocker)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--out" in err and "not a folder" in err
    assert "Traceback" not in err


def test_every_report_judges_the_stopping_distance_after_a_fault(tmp_path: Path) -> None:
    # a sensor fault at cruise: the report names the stop, its distance and its bound
    out = tmp_path / "out"
    assert main(["run", str(REPO / "scenarios" / "faults" / "sensor_nan.yaml"), "--out", str(out), "-q",
                 "--no-trace", "--can-log", "none"]) == 0
    rep = json.loads((out / "report.json").read_text())
    (c,) = [c for c in rep["scenarios"][0]["checks"] if c["name"] == "stop.distance"]
    assert c["verdict"] == "pass" and c["detail"].startswith("1 stop(s) within bounds")
    assert 0.1 < c["value"] < c["bound"] and c["t_s"] == pytest.approx(4.0)
