"""``hil bench --dut process``: ``qolo-controller`` as its own process on the bench's bus
(udp_multicast, a group and port of this test), the drives external (``hil drive-sim``
processes), observed only on the bus. One short forward scenario: exit code, verdict,
the last frames each drive got (an independent listener), the bench's own checks and
the outputs; options process mode cannot honour are refused before anything is sent."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path
from typing import Any, NamedTuple

import can
import pytest

from firmware_bridge.can.odrive import codec as oc
from hil.dut.bus_observer import DriveTraffic
from hil.dut.drive_frames import OTHER, RUN, RUNNING, STOP, STOPPED, VEL, TrafficWords
from hil.dut.drive_frames.odrive import WORDS as ODRIVE
from tests.support.can_env import (
    DRIVE_SIM_LAUNCH,
    FrameListener,
    udp_bus_or_skip,
)
from tests.support.host_stall import rerun_if_stalled
from tests.support.processes import end, run, start
from tests.support.timing_checks import PROCESS_TIMING

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

ROOT = Path(__file__).resolve().parents[3]
VEHICLE = ROOT / "scenarios" / "process" / "vehicles" / "qolo_process.yaml"
#: a CiA 402 drive's words (the decoder's, for an rpm vehicle)
CIA402 = TrafficWords(vel="RPDO1 target velocity", unit="rpm", run="Operation enabled",
                      stop="quick stop or disable voltage", report="statusword",
                      keep_alive=True)
V_MAX_MPS, SCALE = 1.5, 0.25     # qolo limits.v_max_mps and the bench's default scale, restated
RT_PRIORITY = 20                 # the simulators, where permitted (as tests/hil/run/test_bench.py)


@pytest.fixture
def bus() -> tuple[str, int]:
    return udp_bus_or_skip(0x5148)


def _drive_sim(group: str, port: int, vehicle: str = "qolo") -> subprocess.Popen[str]:
    p = start([sys.executable, "-c", DRIVE_SIM_LAUNCH, str(port), "drive-sim",
               "--interface", "udp_multicast", "--channel", group, "--vehicle",
               vehicle, "--duration", "60", "--status-period", "100"], cwd=ROOT,
              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        os.sched_setscheduler(p.pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    except (OSError, AttributeError):
        pass
    return p


def _scenario(tmp: Path, vehicle: str | Path = VEHICLE) -> Path:
    p = tmp / "bench_forward.yaml"
    p.write_text(f"""name: bench_forward
description: process mode on the bench; neutral until READY (the start-up margin of scenarios/process/), forward lean, release
vehicle: {vehicle}
limits_scale: 0.25
golden: none
duration_s: 5.4
input:
  - {{t_s: 0.0, posture: neutral}}
  - {{t_s: 2.0, posture: forward, pressure: 0.9}}
  - {{t_s: 3.8, posture: neutral}}
expect:
  - {{name: ready before the lean, check: state_at, t_s: 1.9, state: READY}}
  - {{name: drives forward, check: bounds, signal: v_cmd_mps, min: 0.2, from_s: 3.4, until_s: 3.8}}
  - {{name: stops after release, check: reaches, signal: v_cmd_mps, value: 0, within_s: 1.4,
     from_s: 3.8}}
""")
    return p


def _bench(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    # the bench starts the program: both end with the test (tests/support/processes.py)
    return run([sys.executable, "-m", "hil.cli.main", "bench", *args], timeout, cwd=ROOT,
               stdin=subprocess.DEVNULL, text=True)


class BenchSession(NamedTuple):
    run: subprocess.CompletedProcess[str]
    report: dict[str, Any]
    scenario: dict[str, Any]
    checks: dict[str, dict[str, Any]]
    out: Path
    listener: FrameListener


def _session(bus: tuple[str, int], tmp: Path, procs: list[subprocess.Popen[str]],
             vehicle: str, sim_vehicle: str) -> BenchSession:
    """``hil bench --dut process`` of the forward scenario on ``vehicle``, its drives a
    ``hil drive-sim`` process of ``sim_vehicle``, with an independent listener's frames.
    No check failed but the machine-dependent timing ones (asserted here)."""
    group, port = bus
    scenario = _scenario(tmp, vehicle)

    def attempt(n: int) -> BenchSession:
        sim = _drive_sim(group, port, sim_vehicle)
        procs.append(sim)
        lis = FrameListener(group, port)
        out = tmp / ("out" if n == 0 else "out_rerun")
        try:
            r = _bench(str(scenario), "--dut", "process", "--vehicle", vehicle,
                       "--interface", "udp_multicast", "--channel", group,
                       "--can-option", f"port={port}", "--wheels-lifted", "--out", str(out))
        finally:
            lis.close()
            end(sim)   # a rerun gets drives of its own, from power-up
        report = json.loads((out / "report.json").read_text())
        (scn,) = report["scenarios"]
        return BenchSession(r, report, scn, {c["name"]: c for c in scn["checks"]}, out, lis)

    def untimed_failures(s: BenchSession) -> dict[str, str]:
        return {n: c["detail"] for n, c in s.checks.items()
                if c["verdict"] == "fail" and n not in PROCESS_TIMING}

    # a session that fails other than on timing while the host stalled is run once more
    # (tests/support/host_stall.py), and that session is the one judged
    session = rerun_if_stalled(attempt, lambda s: not untimed_failures(s),
                               "hil bench --dut process")
    bad = untimed_failures(session)
    assert not bad, (bad, session.run.stderr[-2000:])
    return session


def test_bench_drives_the_program_against_external_drives(
        bus: tuple[str, int], tmp_path: Path, procs: list[subprocess.Popen[str]]) -> None:
    r, report, scn, checks, out, lis = _session(bus, tmp_path, procs, str(VEHICLE), "qolo")
    assert r.returncode in (0, 1) and (r.returncode == 0) == (scn["verdict"] == "pass")
    assert report["meta"]["dut"] == "process"
    assert scn["metrics"]["dut"]["exit_code"] == 0           # SIGTERM: its controlled stop
    # real time: what was asked (the banner), and what each side got (the report)
    assert "sched_fifo=asked per run: the bench's loop 20, the program 30" in r.stderr
    rt = scn["bench"]["realtime"]
    assert rt == scn["metrics"]["dut"]["realtime"]
    assert rt["bench"].startswith(("sched_fifo=priority 20", "sched_fifo=SCHED_FIFO refused")), rt
    assert rt["program"].startswith(("sched_fifo=priority 30", "sched_fifo=SCHED_FIFO refused")), rt
    # the bench's own checks, judged from the bus
    for side in ("left", "right"):
        for name in ("bench.startup", "bench.stop_sequence", "bench.stop", "bench.alive",
                     "bench.tracking", "bench.heartbeat_rate"):
            assert checks[f"{name}.{side}"]["verdict"] == "pass", checks.get(f"{name}.{side}")
    assert checks["bench.completed"]["verdict"] == "pass"
    assert checks["gate.v_ref"]["verdict"] == "not_run"
    assert scn["bench"]["dut"] == "process" and "fallback_stop" not in scn["bench"]
    # the last frames each drive got, seen by an independent listener: zero, then IDLE
    for node in (0, 1):
        vel, state = [b for _, b in lis.host_cmds(node)][-2:]
        assert isinstance(vel, oc.SetInputVel) and vel.vel_turns_s == 0.0
        assert isinstance(state, oc.SetAxisState) and state.requested_state == oc.AxisState.IDLE
    # the program ran the bench's scaled vehicle
    folder = out / "bench_forward"
    from hil.record.signals import Signals

    sig = Signals.read_csv(folder / "signals.csv")
    assert 0.2 < float(sig["v_cmd_mps"].max()) <= SCALE * V_MAX_MPS + 1e-6
    for key in ("signals", "can_log", "trace", "controller_log"):
        assert Path(scn["outputs"][key]).is_file(), key
    assert (out / "junit.xml").is_file()


def test_bench_drives_the_program_against_external_cia402_drives(
        bus: tuple[str, int], tmp_path: Path, procs: list[subprocess.Popen[str]]) -> None:
    # the same session on CiA 402 drives (hil drive-sim --protocol cia402): the bench
    # reads their start-up (enable operation, then the statusword's Operation enabled)
    # and their stop (target 0 with quick stop, then the statusword disabled)
    _, _, scn, checks, _, lis = _session(bus, tmp_path, procs, "qolo_cia402", "qolo_cia402")
    assert scn["metrics"]["dut"]["exit_code"] == 0
    for side in ("left", "right"):
        for name in ("bench.startup", "bench.stop_sequence", "bench.stop", "bench.alive",
                     "bench.tracking", "bench.heartbeat_rate", "bench.feedback_rate"):
            assert checks[f"{name}.{side}"]["verdict"] == "pass", checks.get(f"{name}.{side}")
    # the program exits right after its stop: nothing kept alive by it, the drive disabled
    assert "then quick stop or disable voltage" in checks["bench.stop_sequence.left"]["detail"]
    assert "fallback_stop" not in scn["bench"]
    # the independent listener: each drive's last RPDO1 is target 0 with quick stop
    from firmware_bridge.can.cia402.od import drive_model
    from firmware_bridge.config import load_vehicle

    cia = load_vehicle("qolo_cia402")
    layout = drive_model(cia).rpdo1
    for node in (cia.drive.node_ids.left, cia.drive.node_ids.right):
        last = [m for m in lis.frames if m.arbitration_id == 0x200 + node][-1]
        fields = dict(zip(layout.entries, layout.codec.unpack(bytes(last.data)), strict=True))
        assert fields[(0x6040, 0)] == 0x0002 and fields[(0x60FF, 0)] == 0   # CiA 402-2


def test_bench_process_refuses_what_it_cannot_honour(tmp_path: Path) -> None:
    import argparse

    from firmware_bridge.errors import ConfigError
    from hil.cli.bench import process_refusals
    from hil.run.suite import load_suite

    entries = load_suite([ROOT / "scenarios" / "process" / "forward.yaml"], [])
    base = {"live": None, "rt_priority": None, "cpu": None, "stimulus": "inject"}
    process_refusals(argparse.Namespace(**base), entries)   # nothing to refuse
    for key, value, flag in (("rt_priority", 10, "--rt-priority"), ("cpu", 0, "--cpu"),
                             ("live", "rerun+http://127.0.0.1:1/proxy", "--live")):
        with pytest.raises(ConfigError, match=f"^{flag}: not with --dut process"):
            process_refusals(argparse.Namespace(**{**base, key: value}), entries)
    # on the command line: exit 2, one line, nothing written
    r = _bench(str(ROOT / "scenarios" / "process" / "sigkill_driving.yaml"), "--dut",
               "process", "--vehicle", str(VEHICLE), "--interface", "udp_multicast",
               "--channel", "ff15::1", "--wheels-lifted", "--out", str(tmp_path / "x"))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "dut_kill_s" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()


def _traffic(commands: list[tuple[float, str, float]],
             reports: list[tuple[float, str]], words: TrafficWords = ODRIVE) -> DriveTraffic:
    return DriveTraffic(0, words, [t for t, _ in reports], reports, [], commands)


def test_the_stop_sequence_must_end_in_zero_then_idle() -> None:
    from hil.checks.bench import BenchParams
    from hil.run.bench_process import startup_checks, stop_checks, stop_sequence

    idle, closed = float(oc.AxisState.IDLE), float(oc.AxisState.CLOSED_LOOP_CONTROL)
    up = [(0.0, RUN, closed), (1.0, VEL, 3.0)]
    good = _traffic([*up, (5.0, VEL, 0.0), (5.001, STOP, idle)],
                    [(0.05, RUNNING), (5.05, STOPPED)])
    assert stop_sequence(good)[:2] == (True, 5.001)
    for cmds in ([*up, (5.0, VEL, 0.5), (5.001, STOP, idle)],   # not zero before IDLE
                 [*up, (5.0, VEL, 0.0)],                         # never IDLE
                 [*up, (5.0, STOP, idle), (5.1, VEL, 0.0)],      # a command after IDLE
                 [*up, (5.0, VEL, 0.0), (5.1, OTHER, 3.0)],      # another state last
                 []):
        assert not stop_sequence(_traffic(cmds, []))[0], cmds
    late = _traffic(good.commands, [(0.05, RUNNING), (5.9, STOPPED)])   # IDLE too late
    checks, confirm, ok = stop_checks({"left": good, "right": late}, BenchParams())
    verdicts = {c.name: c.verdict for c in checks}
    assert ok and confirm["right"] is None and abs(confirm["left"] - 0.049) < 1e-9
    assert verdicts == {"bench.stop_sequence.left": "pass", "bench.stop_sequence.right": "pass",
                        "bench.stop.left": "pass", "bench.stop.right": "fail"}
    never = _traffic([(0.0, RUN, closed)], [(0.01, STOPPED)])        # asked, never reported
    v = {c.name: c.verdict for c in startup_checks({"left": good, "right": never})}
    assert v == {"bench.startup.left": "pass", "bench.startup.right": "fail"}


def test_a_cia402_stop_keeps_zero_alive_and_nothing_else() -> None:
    # CiA 402: the master keeps each drive's RPDO alive after its quick stop (target 0,
    # the same controlword), since the drive watches its RPDO deadline in every state
    from hil.run.bench_process import stop_sequence

    qs, eo = 0x0002, 0x000F
    up = [(0.0, OTHER, 0x06), (0.01, OTHER, 0x07), (0.02, RUN, eo), (1.0, VEL, 300.0)]
    stop = [(5.0, VEL, 0.0), (5.0, STOP, qs)]
    alive = [(5.0 + k / 500, VEL, 0.0) for k in range(1, 50)]
    ok, t_stop, detail = stop_sequence(_traffic([*up, *stop, *alive], [], CIA402))
    assert ok and t_stop == 5.0 and "kept alive (49 frames)" in detail, detail
    for bad in ([*up, (5.0, VEL, 12.0), (5.0, STOP, qs), *alive],      # not zero at the stop
                [*up, *stop, *alive, (5.2, VEL, 40.0)],                # moving again after it
                [*up, *alive]):                                         # never stopped
        assert not stop_sequence(_traffic(bad, [], CIA402))[0], bad


def test_the_fallback_stop_sends_zero_then_idle_to_both_drives() -> None:
    from firmware_bridge.config import CanConfig, load_vehicle
    from hil.run.bench_process import _fallback_stop

    cfg = CanConfig(interface="virtual", channel=f"fallback-{random.getrandbits(32)}",
                    bitrate=500_000)
    obs = type("Obs", (), {"cfg": cfg, "vehicle": load_vehicle("qolo")})()
    with can.Bus(interface="virtual", channel=cfg.channel) as spy:
        text = _fallback_stop(obs)   # type: ignore[arg-type]
        got = []
        while (m := spy.recv(0.2)) is not None:
            got.append(oc.split_id(m.arbitration_id) + (bytes(m.data),))
    assert text == "zero velocity and IDLE sent to both drives by the bench"
    for node in (0, 1):
        mine = [oc.decode(cmd, data) for n, cmd, data in got if n == node]
        assert mine[-2:] == [oc.SetInputVel(0.0, 0.0), oc.SetAxisState(int(oc.AxisState.IDLE))]


def test_the_fallback_stop_disables_both_cia402_drives() -> None:
    # the bench's master never started them, so the protocol's own stop would send
    # nothing: each drive's RPDO1 with target 0 and disable voltage instead
    from firmware_bridge.can.cia402.od import drive_model
    from firmware_bridge.config import CanConfig, load_vehicle
    from hil.run.bench_process import _fallback_stop

    cia = load_vehicle("qolo_cia402")
    cfg = CanConfig(interface="virtual", channel=f"fallback-{random.getrandbits(32)}",
                    bitrate=500_000)
    obs = type("Obs", (), {"cfg": cfg, "vehicle": cia})()
    with can.Bus(interface="virtual", channel=cfg.channel) as spy:
        text = _fallback_stop(obs)   # type: ignore[arg-type]
        got = []
        while (m := spy.recv(0.2)) is not None:
            got.append(m)
    assert text == "target 0 with disable voltage sent to both drives (RPDO1) by the bench"
    layout = drive_model(cia).rpdo1
    ids = cia.drive.node_ids
    assert [m.arbitration_id for m in got] == [0x200 + ids.left, 0x200 + ids.right]
    for m in got:
        fields = dict(zip(layout.entries, layout.codec.unpack(bytes(m.data)), strict=True))
        assert fields[(0x6040, 0)] == 0x0000 and fields[(0x60FF, 0)] == 0   # CiA 402-2

