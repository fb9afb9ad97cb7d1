"""``hil bench`` on a CiA 402 vehicle, emulated: ``hil drive-sim --protocol cia402`` (two
canopen LocalNode drives) in its own process on udp_multicast, the bench in another,
real time. The bench's link checks read CiA 402's heartbeats (700h + node) and
TPDO1 (180h + node); the stop at the end leaves both drives not enabled."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import can
import pytest
import yaml

from tests.support.can_env import udp_multicast_unusable
from tests.support.processes import end, start
from tests.support.timing_checks import BENCH_LOOP_TIMING

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

ROOT = Path(__file__).resolve().parents[3]
#: timing checks a loaded, shared machine may fail (not what is under test here)
TIMING = BENCH_LOOP_TIMING | {
    "bench.latency.left", "bench.latency.right", "bench.tracking.left", "bench.tracking.right",
    "stop.release",
    *(f"bench.{w}_rate.{s}" for w in ("heartbeat", "feedback") for s in ("left", "right"))}


def _relaxed_vehicle(tmp: Path) -> Path:
    """qolo_cia402 with the link bounds relaxed (as the link contract does across
    processes): a loaded machine stalls real-time processes; the wiring is under test."""
    from firmware_bridge.config import load_vehicle, nominal_profile_path
    v = load_vehicle("qolo_cia402")
    data = v.model_dump(mode="json")
    data["nominal_profile"] = str(nominal_profile_path("qolo_cia402"))
    data["drive"].update(command_watchdog_s=0.5, heartbeat_timeout_s=1.0,
                         feedback_timeout_s=0.5, startup_timeout_s=5.0, sdo_timeout_s=0.2)
    p = tmp / "qolo_cia402_relaxed.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_emulated_cia402_bench(tmp_path: Path) -> None:
    port = random.randint(20_000, 60_000)
    group = f"ff15::5149:{os.getpid() & 0xFFFF:x}:{random.getrandbits(16):x}"
    why = udp_multicast_unusable(group, port)
    if why is not None:
        pytest.skip(f"udp_multicast unusable here: {why}")
    vehicle = _relaxed_vehicle(tmp_path)
    scn = tmp_path / "bench_fwd.yaml"
    scn.write_text("name: bench_fwd\ndescription: neutral, forward lean, release\n"
                   f"vehicle: {vehicle}\nduration_s: 4\ninput:\n"
                   "  - {t_s: 0.0, posture: neutral}\n"
                   "  - {t_s: 1.2, posture: forward, pressure: 0.9}\n"
                   "  - {t_s: 3.2, posture: neutral}\n")
    common = ["--interface", "udp_multicast", "--channel", group, "--can-option", f"port={port}"]
    sim = start([sys.executable, "-m", "hil.cli.main", "drive-sim", *common,
                 "--vehicle", str(vehicle), "--protocol", "cia402",
                 "--duration", "40", "--status-period", "100"], cwd=ROOT,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert sim.stdout is not None and sim.stdout.readline().startswith("drive-sim:")
        out = tmp_path / "out"
        b = subprocess.run([sys.executable, "-m", "hil.cli.main", "bench", str(scn), *common,
                            "--vehicle", str(vehicle), "--out", str(out), "--wheels-lifted"],
                           cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                           timeout=60, check=False)
    finally:
        end(sim, signal.SIGKILL)
    assert b.returncode in (0, 1), b.stderr
    report = json.loads((out / "report.json").read_text())["scenarios"][0]
    checks = {c["name"]: c for c in report["checks"]}
    failed = {n for n, c in checks.items() if c["verdict"] != "pass"}
    assert failed <= TIMING, (failed, [checks[n]["detail"] for n in failed], b.stderr[-2000:])
    for name in ("bench.alive.left", "bench.alive.right", "bench.stop.left", "bench.stop.right",
                 "bench.completed", "bench.drive_fault"):
        assert checks[name]["verdict"] == "pass", checks[name]
    for side in ("left", "right"):   # the tap knows CiA 402's COB-IDs
        for what in ("heartbeat", "feedback"):
            assert " from 0 frames" not in checks[f"bench.{what}_rate.{side}"]["detail"]
    assert report["bench"]["startup"]["ready"]
    ids = {m.arbitration_id for m in can.LogReader(out / "bench_fwd" / "can.blf")}
    assert {0x201, 0x202, 0x181, 0x182, 0x701, 0x702, 0x601, 0x581} <= ids
