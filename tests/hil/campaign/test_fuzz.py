"""``hil fuzz``: the generator is deterministic per seed and every scenario it makes
is valid; shrinking a failure found on a doctored vehicle (the backward gate allowed
at speed) gives a smaller scenario that still fails the same check; bad input is one
line, exit 2, nothing run."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.campaign.fuzz import FuzzSpec, generate, make_spec
from hil.campaign.fuzz_campaign import SHRUNK_DIR, run_fuzz, shrink_failures, write_campaign
from hil.campaign.shrink import write_yaml
from hil.cli.main import main
from hil.run.executors import InlineExecutor
from hil.run.runner import RunOptions, run_scenario_file
from hil.scenario.faults import FAULT_KINDS
from hil.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[3]
DOCTORED = REPO / "scenarios" / "negative" / "vehicles" / "qolo_standstill_2mps.yaml"
FAST = RunOptions(trace=False, can_log_suffix=None)
#: digest of the first 8 scenarios of seed 1234 (qolo, all faults, all riders): pins the
#: stream of draws, so a change of generator, numpy bit stream or platform shows here
#: (re-pinned when generated scenarios gained `golden: none` and drive error names of the
#: vehicle's firmware generation: intended format changes, not a change of the draws)
PINNED = "af8e4b827e2f92c11820c690206305eea34840cc222f02ef6e3888554ccc7617"


def _digest(spec: FuzzSpec, n: int) -> str:
    _, vehicle = make_spec(spec.vehicle, spec.n, spec.seed)
    data = [generate(spec, vehicle, i) for i in range(n)]
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def test_same_seed_same_scenarios_on_every_machine() -> None:
    spec, vehicle = make_spec("qolo", 8, 1234, None, "all", "all")
    assert _digest(spec, 8) == PINNED
    again, _ = make_spec("qolo", 50, 1234, None, "all", "all")  # n does not matter
    assert [generate(again, vehicle, i) for i in range(8)] == \
        [generate(spec, vehicle, i) for i in range(8)]
    other, _ = make_spec("qolo", 8, 1235, None, "all", "all")
    assert _digest(other, 8) != PINNED


def test_written_campaign_is_the_same_bytes_twice(tmp_path: Path) -> None:
    spec, vehicle = make_spec(str(DOCTORED), 6, 7, "2..5", "all", "all")
    a = write_campaign(spec, vehicle, tmp_path / "a")
    b = write_campaign(spec, vehicle, tmp_path / "b")
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]


@settings(max_examples=150)
@given(seed=st.integers(0, 2**40), index=st.integers(0, 10**6),
       vehicle=st.sampled_from(["qolo", "qolo_row8", "qolo_matrix"]),
       lo=st.integers(1000, 30000), span=st.integers(0, 30000),
       faults=st.sampled_from(["all", "none", "sensor_stuck,frame_loss", "drive_error"]))
def test_every_generated_scenario_is_valid(tmp_path_factory: pytest.TempPathFactory, seed: int,
                                           index: int, vehicle: str, lo: int, span: int,
                                           faults: str) -> None:
    lo_s, hi_s = lo / 1000, (lo + span) / 1000  # ms steps, as --duration-s takes them
    spec, veh = make_spec(vehicle, 1, seed, f"{lo_s}..{hi_s}", faults, "all")
    data = generate(spec, veh, index)
    path = write_yaml(data, tmp_path_factory.mktemp("g") / "s.yaml")
    scn = load_scenario(path)  # the full schema, and names and times against the vehicle
    assert lo_s <= scn.duration_s <= hi_s
    assert {f.kind for f in scn.faults} <= set(spec.faults)
    assert scn.input and scn.input[0].t_s == 0.0


def test_generator_covers_bounces_presses_at_speed_and_every_fault() -> None:
    spec, veh = make_spec("qolo", 300, 11, "3..12", "all", "all")
    debounce = veh.safety.thumb_debounce_s
    bounces = at_speed = 0
    kinds, riders = set(), set()
    for i in range(300):
        d = generate(spec, veh, i)
        riders.add(d["rider"])
        kinds |= {f["kind"] for f in d.get("faults", [])}
        segs = d["input"]
        for p in d.get("thumbs", []):
            bounces += p["until_s"] - p["t_s"] < debounce
            seg = max((s for s in segs if s["t_s"] <= p["t_s"]), key=lambda s: s["t_s"])
            at_speed += seg.get("posture", "x") not in ("neutral", "x") or \
                seg.get("pressure", 0) > 0
    assert bounces > 20 and at_speed > 20
    assert kinds == set(FAULT_KINDS) and len(riders) == 9


def _first_failure(tmp_path: Path):
    spec, veh = make_spec(str(DOCTORED), 8, 5, "3..8", "none", "nominal")
    out = tmp_path / "camp"
    outcome = run_fuzz(spec, veh, out, InlineExecutor(), FAST, checks_vehicle="qolo",
                       do_shrink=False)
    fails = [r for r in outcome.results if not r.suite_passed]
    return out, outcome, fails


def test_campaign_on_a_doctored_vehicle_finds_and_shrinks_the_gate_at_speed(
        tmp_path: Path) -> None:
    out, outcome, fails = _first_failure(tmp_path)
    assert len(outcome.results) == 8 and not outcome.interrupted
    assert fails, "the campaign must find the gate opening at speed"
    first = fails[0]
    assert first.failures[0].name == "gate.standstill"
    paths = {p.stem: p for p in (out / "scenarios").glob("*.yaml")}
    [rec] = shrink_failures([first], paths, out, FAST, max_runs=60)
    assert rec.check == "gate.standstill" and rec.shrunk is not None
    before, after = rec.shrunk.size_before, rec.shrunk.size_after
    assert after < before and (after[0] < before[0] or after[1] < before[1])
    # saved under the run with its trace, with the doctored vehicle beside it
    assert rec.yaml_path == out / SHRUNK_DIR / f"{first.name}.yaml"
    assert (out / SHRUNK_DIR / "vehicles" / DOCTORED.name).is_file()
    assert (rec.run_dir / "trace.rrd").stat().st_size > 0
    assert (rec.run_dir / "signals.csv").is_file()
    # the saved file, run again as it is, fails the same check
    again = run_scenario_file(rec.yaml_path, tmp_path / "again", FAST)
    assert "gate.standstill" in {c.name for c in again.failures}
    # and on the shipped vehicle the same input passes that check: the vehicle file is at fault
    data = yaml.safe_load(rec.yaml_path.read_text())
    data["vehicle"] = "qolo"
    fixed = run_scenario_file(write_yaml(data, tmp_path / "fixed.yaml"), tmp_path / "f", FAST)
    assert "gate.standstill" not in {c.name for c in fixed.failures}


@pytest.mark.parametrize("argv,fragment", [
    (["--n", "0"], "--n"),
    (["--faults", "sensor_smoke"], "sensor_smoke"),
    (["--rider", "p9"], "p9"),
    (["--duration-s", "8..3"], "empty"),
    (["--duration-s", "0.2..3"], "inside"),
    (["--duration-s", "3..9000"], "inside"),
    (["--duration-s", "soon"], "A..B"),
    (["--duration-s", "2.0001..3"], "steps"),
    (["--vehicle", "qolo_x"], "qolo_x"),
    # no cluster there; without Ray installed, how to install it
    (["--executor", "ray", "--address", "127.0.0.1:9"], "127.0.0.1:9|qolo-hil[cluster]"),
    (["--address", "auto"], "--address"),
    (["-j", "0"], "-j"),
])
def test_bad_input_is_one_line_exit_2_nothing_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        fragment: str) -> None:
    base = {"--vehicle": "qolo", "--n": "3", "--seed": "1"}
    args = list(argv)
    for k, v in base.items():
        if k not in args:
            args += [k, v]
    out = tmp_path / "out"
    assert main(["fuzz", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert any(f in err for f in fragment.split("|")), err
    assert not out.exists()


def test_cli_campaign_reports_every_scenario(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = main(["fuzz", "--vehicle", "qolo", "--n", "3", "--seed", "2", "--faults", "none",
                 "--duration-s", "2..3", "--no-shrink", "-q", "--out", str(out)])
    rep = json.loads((out / "report.json").read_text())
    assert code == (0 if rep["summary"]["ok"] else 1)
    assert [s["name"] for s in rep["scenarios"]] == [f"fuzz_s2_{i:05d}" for i in range(3)]
    assert rep["meta"]["seed"] == 2 and rep["summary"]["planned"] == 3
    assert all(len(s["metrics"]["command_sha256"]) == 64 for s in rep["scenarios"])
    assert (out / "junit.xml").is_file() and len(list((out / "scenarios").glob("*.yaml"))) == 3
    # the worst stopping distance over the campaign is that of one scenario's stop.distance
    worst = rep["worst_stop"]
    stops = {s["name"]: c for s in rep["scenarios"] for c in s["checks"]
             if c["name"] == "stop.distance" and c["value"] is not None}
    assert worst["scenarios"] == len(stops)
    if stops:
        assert worst["distance_m"] == max(c["value"] for c in stops.values())
        assert stops[worst["scenario"]]["value"] == worst["distance_m"]
        assert "worst stopping distance:" in capsys.readouterr().out


def test_checks_vehicle_must_share_channels_and_rates(tmp_path: Path) -> None:
    from firmware_bridge.errors import ConfigError

    base = {"description": "judge", "vehicle": str(DOCTORED), "duration_s": 2.0,
            "input": [{"t_s": 0.0, "posture": "neutral"}]}
    scn = load_scenario(write_yaml({**base, "checks_vehicle": "qolo"}, tmp_path / "a.yaml"))
    judge = scn.resolved.checks_vehicle
    assert judge is not None
    assert judge.safety.standstill_v_mps < scn.resolved.vehicle.safety.standstill_v_mps
    assert load_scenario(write_yaml(base, tmp_path / "b.yaml")).resolved.checks_vehicle is None
    with pytest.raises(ConfigError, match=r"checks_vehicle: .*same channels"):
        load_scenario(write_yaml({**base, "checks_vehicle": "qolo_row8"}, tmp_path / "c.yaml"))
    with pytest.raises(ConfigError, match="checks_vehicle"):
        load_scenario(write_yaml({**base, "checks_vehicle": "nope"}, tmp_path / "d.yaml"))
