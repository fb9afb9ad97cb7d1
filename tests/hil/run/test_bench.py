"""``hil bench`` against the emulated bench: ``hil drive-sim`` processes on udp_multicast.

Every test uses its own multicast group *and UDP port*: python-can's udp_multicast
binds the wildcard address, so on one host every group on a port hears the others
(parallel test runs would cross-talk); ``hil drive-sim`` has no port option, so its
process is started through a two-line launcher that sets the bus's default port.
A listener on the group sees what went over the "bus" independently of the
bench's own CAN log. Timing checks (jitter, overruns) depend on the machine and
are not pass criteria here; the safety, tracking and link checks are.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.rt import SlackGc
from hil.checks.bench import (
    BenchParams,
    DriveFrameTap,
    check_latency,
    check_tracking,
    load_bench_params,
)
from hil.cli.bench import apply_realtime, confirm_wheels_lifted
from hil.record.signals import BASE_COLUMNS, Signals
from hil.run.bench_session import scaled_vehicle
from tests.support.can_env import (
    DRIVE_SIM_LAUNCH,
    HOST_CMDS,
    FrameListener,
    udp_multicast_unusable,
)
from tests.support.processes import end, rerun_binary, start
from tests.support.timing_checks import BENCH_LOOP_TIMING

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

ROOT = Path(__file__).resolve().parents[3]
V_MAX_MPS = 1.5          # qolo.yaml limits.v_max_mps, restated
SCALE = 0.25             # the bench's default limits scale, restated
RT_PRIORITY = 20         # SCHED_FIFO for the bench and the simulators, where permitted


# -- helpers ----------------------------------------------------------------------------
def _group() -> str:
    return f"ff15::5147:{os.getpid() & 0xFFFF:x}:{random.getrandbits(16):x}"


PORT = random.randint(20_000, 60_000)   # re-drawn per test by the ``group`` fixture

@pytest.fixture
def group() -> str:
    global PORT
    PORT = random.randint(20_000, 60_000)
    g = _group()
    why = udp_multicast_unusable(g, PORT)
    if why is not None:
        pytest.skip(f"udp_multicast unusable here: {why}")
    return g


def _scenario(tmp: Path, duration_s: float, name: str = "bench_fwd") -> Path:
    p = tmp / f"{name}.yaml"
    p.write_text(f"""name: {name}
description: neutral, full forward lean, release
vehicle: qolo
limits_scale: 0.25
golden: none
duration_s: {duration_s}
input:
  - {{t_s: 0.0, posture: neutral}}
  - {{t_s: 1.2, posture: forward, pressure: 0.9}}
  - {{t_s: {duration_s - 0.8}, posture: neutral}}
""")
    return p


@pytest.fixture
def listener(group: str) -> Iterator[FrameListener]:
    lis = FrameListener(group, PORT)
    yield lis
    lis.close()


def _realtime(p: subprocess.Popen[str]) -> subprocess.Popen[str]:
    """Give a drive simulator SCHED_FIFO where permitted: on a shared CI box a simulator
    starved for 50 ms is a (correctly) detected feedback loss."""
    try:
        os.sched_setscheduler(p.pid, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    except (OSError, AttributeError):
        pass
    return p


def _sim(channel: str, node_ids: str | None = None, interface: str = "udp_multicast"
         ) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-c", DRIVE_SIM_LAUNCH, str(PORT), "drive-sim", "--interface", interface,
           "--channel", channel, "--vehicle", "qolo", "--duration", "60",
           "--status-period", "100"]
    if node_ids:
        cmd += ["--node-ids", node_ids]
    return _realtime(start(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True))


def _bench(args: list[str], procs: list[subprocess.Popen[str]]) -> subprocess.Popen[str]:
    p = start([sys.executable, "-m", "hil.cli.main", "bench", *args], cwd=ROOT,
              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
              text=True)
    procs.append(p)
    return p


def _udp_args(group: str, out: Path, *extra: str) -> list[str]:
    return ["--vehicle", "qolo", "--interface", "udp_multicast", "--channel", group,
            "--out", str(out), "--rt-priority", str(RT_PRIORITY),
            "--can-option", f"port={PORT}", *extra]


def _report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


def _checks(scn: dict) -> dict[str, dict]:
    return {c["name"]: c for c in scn["checks"]}


def _last_two_from_log(path: Path, node: int) -> list[object]:
    """The last two host-to-drive commands to ``node`` in the bench's CAN log."""
    sent: list[object] = []
    for m in can.LogReader(path):
        n, cmd = oc.split_id(m.arbitration_id)
        if n == node and cmd in HOST_CMDS and not m.is_rx and not m.is_remote_frame:
            sent.append(oc.decode(cmd, bytes(m.data)))
    return sent[-2:]


def _assert_stopped(last_two: list[object]) -> None:
    assert len(last_two) == 2
    vel, state = last_two
    assert isinstance(vel, oc.SetInputVel) and vel.vel_turns_s == 0.0
    assert isinstance(state, oc.SetAxisState) and state.requested_state == oc.AxisState.IDLE


# -- the emulated bench, end to end ------------------------------------------------------
#: the documented first session's scenario (README, docs/bench.md): written for the
#: bench's default limits scale, so its expectations are pass criteria too
FIRST_SESSION = ROOT / "scenarios" / "bench" / "forward.yaml"


def test_emulated_bench_end_to_end(group: str, listener: FrameListener, tmp_path: Path,
                                   procs: list[subprocess.Popen[str]]) -> None:
    procs.append(_sim(group))
    out = tmp_path / "out"
    b = _bench([str(FIRST_SESSION), *_udp_args(group, out, "--wheels-lifted")], procs)
    _stdout, stderr = b.communicate(timeout=60)
    assert b.returncode in (0, 1), stderr
    scn = _report(out)["scenarios"][0]
    failed = {n for n, c in _checks(scn).items() if c["verdict"] != "pass"}
    assert failed <= BENCH_LOOP_TIMING, (failed, stderr)
    assert b.returncode == (1 if failed else 0)
    for name in ("speed.v_max", "gate.v_ref", "interlock.start", "bench.completed",
                 "bench.tracking.left", "bench.tracking.right", "bench.latency.left",
                 "bench.heartbeat_rate.right", "bench.feedback_rate.left", "bench.alive.left",
                 "bench.error_frames", "bench.stop.right", "cycle.jitter"):
        assert name in _checks(scn)
    bench = scn["bench"]
    assert bench["ended"]["reason"] == "completed" and bench["startup"]["ready"]
    motion = bench["loop"]["tasks"]["motion"]
    for k in ("jitter_p50_ns", "jitter_p99_ns", "jitter_max_ns", "period_p99_ns", "overruns"):
        assert isinstance(motion[k], int | float), k
    assert bench["loop"]["latency"]["sample_to_frame"]["count"] > 1000
    assert bench["drives"]["right"]["latency"]["steps"], "the forward lean is a step"
    assert "sched_fifo" in bench["realtime"] and bench["realtime"]["gc"]["collections"] > 0
    # scaled limits enforced: the rider asks for more than 25 % of v_max
    folder = out / "forward"
    cols = np.genfromtxt(folder / "signals.csv", delimiter=",", names=True,
                         dtype=None, encoding="utf-8")
    v = np.abs(cols["v_cmd_mps"].astype(float))
    assert v.max() <= SCALE * V_MAX_MPS + 1e-9
    assert v.max() >= 0.9 * SCALE * V_MAX_MPS
    # the CAN log is readable by python-can and holds both drives' traffic
    log = list(can.LogReader(folder / "can.blf"))
    ids = {m.arbitration_id for m in log}
    for node in (0, 1):
        for cmd in (oc.CMD_HEARTBEAT, oc.CMD_GET_ENCODER_ESTIMATES, oc.CMD_SET_INPUT_VEL):
            assert oc.arbitration_id(node, cmd) in ids
    # udp_multicast hands the bench its own frames back: each is logged once, when sent
    vel = [m for m in log if m.arbitration_id == oc.arbitration_id(0, oc.CMD_SET_INPUT_VEL)]
    assert all(not m.is_rx for m in vel)
    assert len(vel) <= motion["calls"] + 300   # one per tick (+ the drive start-up's)
    assert (folder / "trace.rrd").stat().st_size > 0
    assert (out / "junit.xml").exists()
    for node in (0, 1):
        _assert_stopped(_last_two_from_log(folder / "can.blf", node))
    # the bench's own capture gives the run's verdicts (hil check-log --scenario)
    from hil.capture.agreement import check_own_capture
    from hil.record.results import CheckResult
    from hil.scenario.load import load_scenario

    run = [CheckResult(c["name"], c["verdict"], c["detail"]) for c in scn["checks"]]
    agreement = check_own_capture(load_scenario(FIRST_SESSION), run, folder / "can.blf",
                                  wall_clock=True)
    assert agreement.ok, agreement.summary()


# -- interlocks ---------------------------------------------------------------------------
def test_refuses_without_wheels_lifted(group: str, listener: FrameListener, tmp_path: Path,
                                       procs: list[subprocess.Popen[str]]) -> None:
    out = tmp_path / "out"
    b = _bench([str(_scenario(tmp_path, 3.0)), *_udp_args(group, out)], procs)
    _, stderr = b.communicate(timeout=30)
    time.sleep(0.3)
    assert b.returncode == 2
    assert stderr.strip().count("\n") == 0 and "--wheels-lifted" in stderr
    assert listener.frames == [], "no frame may be sent before the interlock is satisfied"
    assert not out.exists()


@pytest.mark.parametrize("scale", ["1.5", "0", "nan"])
def test_limits_scale_out_of_range_refused(group: str, tmp_path: Path, scale: str,
                                           procs: list[subprocess.Popen[str]]) -> None:
    b = _bench([str(_scenario(tmp_path, 3.0)), *_udp_args(group, tmp_path / "o"),
                "--wheels-lifted", "--limits-scale", scale], procs)
    _, stderr = b.communicate(timeout=30)
    assert b.returncode == 2
    assert stderr.strip().count("\n") == 0 and "--limits-scale" in stderr


def test_startup_abort_names_the_missing_drive(group: str, listener: FrameListener, tmp_path: Path,
                                               procs: list[subprocess.Popen[str]]) -> None:
    procs.append(_sim(group, node_ids="0,40"))      # the left drive only
    out = tmp_path / "out"
    b = _bench([str(_scenario(tmp_path, 3.0)), *_udp_args(group, out, "--wheels-lifted",
                                                          "--no-trace")], procs)
    _, stderr = b.communicate(timeout=30)
    assert b.returncode == 1, stderr
    assert "drive right (node 1): no heartbeat within 2.0 s" in stderr
    assert "drive left" not in stderr.split("aborted:")[-1]
    scn = _report(out)["scenarios"][0]
    assert scn["verdict"] == "error" and not scn["bench"]["startup"]["ready"]
    time.sleep(0.2)
    _assert_stopped([b for _, b in listener.host_cmds(0)][-2:])   # the one that came up


def test_drive_killed_mid_run_stops_safely(group: str, listener: FrameListener, tmp_path: Path,
                                           procs: list[subprocess.Popen[str]]) -> None:
    left, right = _sim(group, node_ids="0,40"), _sim(group, node_ids="41,1")
    procs += [left, right]
    out = tmp_path / "out"
    b = _bench([str(_scenario(tmp_path, 8.0)), *_udp_args(group, out, "--wheels-lifted",
                                                          "--no-trace")], procs)
    assert listener.wait_driving(1, 20.0), "the bench never drove the right wheel"
    right.kill()
    right.wait(5)
    _, stderr = b.communicate(timeout=30)
    assert b.returncode == 1, stderr
    scn = _report(out)["scenarios"][0]
    checks = _checks(scn)
    assert checks["bench.drive_fault"]["verdict"] == "fail"
    assert "right" in checks["bench.drive_fault"]["detail"]
    # the typed cause, in report.json: a missing drive (heartbeat or feedback), the right one
    cause = scn["faults"][0]["cause"]
    assert cause["kind"] in ("drive_heartbeat_missing", "drive_feedback_missing"), cause
    assert cause["subject"] == "right" and cause["detail"] == "node 1"
    assert scn["bench"]["ended"]["cause"] == cause
    assert checks["bench.alive.right"]["verdict"] == "fail"
    assert "went silent" in checks["bench.alive.right"]["detail"]
    assert checks["bench.alive.left"]["verdict"] == "pass"
    assert checks["bench.stop.left"]["verdict"] == "pass"
    assert checks["stop.fault"]["verdict"] == "pass"
    bench = scn["bench"]
    assert bench["ended"]["reason"] == "drive fault"
    assert bench["drives"]["right"]["silent_since_s"] is not None
    assert bench["drives"]["left"]["silent_since_s"] is None
    assert scn["duration_s"] < 8.0
    time.sleep(0.2)
    for node in (0, 1):
        _assert_stopped([x for _, x in listener.host_cmds(node)][-2:])


def test_sigint_stops_drives_then_reports(group: str, listener: FrameListener, tmp_path: Path,
                                          procs: list[subprocess.Popen[str]]) -> None:
    procs.append(_sim(group))
    out = tmp_path / "out"
    b = _bench([str(_scenario(tmp_path, 30.0)), *_udp_args(group, out, "--wheels-lifted",
                                                           "--no-trace")], procs)
    assert listener.wait_driving(0, 20.0), "the bench never drove"
    b.send_signal(signal.SIGINT)
    _, stderr = b.communicate(timeout=30)
    assert b.returncode == 130, stderr
    rep = _report(out)
    assert rep["meta"]["interrupted"] is True
    scn = rep["scenarios"][0]
    assert scn["bench"]["ended"]["reason"] == "interrupted (SIGINT)"
    assert _checks(scn)["bench.completed"]["verdict"] == "fail"
    # a controlled stop first (timed on the ticks that ran: a tick a loaded host loses
    # is cycle.jitter's failure, hil.checks.base.TickClock)
    assert _checks(scn)["stop.fault"]["verdict"] == "pass", _checks(scn)["stop.fault"]
    assert (out / "junit.xml").exists() and (out / "bench_fwd" / "signals.csv").exists()
    time.sleep(0.2)
    for node in (0, 1):
        _assert_stopped(_last_two_from_log(out / "bench_fwd" / "can.blf", node))
        _assert_stopped([x for _, x in listener.host_cmds(node)][-2:])
    hb = [oc.decode(oc.CMD_HEARTBEAT, bytes(m.data)) for m in listener.frames
          if m.arbitration_id == oc.arbitration_id(0, oc.CMD_HEARTBEAT)]
    assert isinstance(hb[-1], oc.Heartbeat) and hb[-1].axis_state == oc.AxisState.IDLE


# -- socketcan (vcan0) ----------------------------------------------------------------------
# hil bench on SocketCAN runs in the VM lane (scripts/vm-socketcan): tests/socketcan/test_vm_socketcan.py


# -- units ----------------------------------------------------------------------------------
def test_scaled_vehicle_limits() -> None:
    v = load_vehicle("qolo")
    s = scaled_vehicle(v, 0.25)
    assert s.limits.v_max_mps == pytest.approx(0.375)
    assert s.limits.v_back_max_mps == pytest.approx(0.175)
    assert s.limits.omega_max_radps == pytest.approx(1.178 / 4)
    assert s.limits.a_max_mps2 == pytest.approx(0.375)
    assert s.limits.alpha_max_radps2 == pytest.approx(1.125)
    assert s.limits.a_emergency_mps2 == v.limits.a_emergency_mps2 >= s.limits.a_max_mps2
    assert scaled_vehicle(v, 1.0).limits == v.limits
    for bad in (0.0, -0.1, 1.01, float("nan")):
        with pytest.raises(ConfigError):
            scaled_vehicle(v, bad)


def test_bench_params_yaml(tmp_path: Path) -> None:
    p = tmp_path / "bench.yaml"
    p.write_text("tracking_tol_radps: 0.5\nlatency_max_s: 0.08\n")
    params = load_bench_params(p)
    assert params.tracking_tol_radps == 0.5 and params.latency_max_s == 0.08
    assert params.tracking_settle_s == BenchParams().tracking_settle_s
    p.write_text("tracking_tolerance: 0.5\n")
    with pytest.raises(ConfigError, match="tracking_tolerance"):
        load_bench_params(p)


def _signals(lag_s: float, tau_s: float = 0.03, rate_hz: int = 500) -> Signals:
    """A command ramp 0 -> 3 rad/s at 1 s, a first-order drive with a dead time."""
    t = np.arange(0, 3.0, 1.0 / rate_hz)
    cmd = np.clip((t - 1.0) * 10.0, 0.0, 3.0)
    meas = np.zeros_like(t)
    k = 1.0 - np.exp(-1.0 / (rate_hz * tau_s))
    d = round(lag_s * rate_hz)
    for i in range(1, t.size):
        meas[i] = meas[i - 1] + k * (cmd[max(0, i - d)] - meas[i - 1])
    cols = {c: np.zeros_like(t) for c in BASE_COLUMNS}
    cols.update(t_s=t, state=np.full(t.size, 3.0), wheel_left_cmd_radps=cmd,
                wheel_right_cmd_radps=cmd, wheel_left_meas_radps=meas,
                wheel_right_meas_radps=meas)
    return Signals(cols, ())


def test_tracking_and_latency_checks() -> None:
    params = BenchParams()
    good, slow = _signals(0.01), _signals(0.2)
    tr, fig = check_tracking(good, "left", params, 500)
    assert tr.passed and fig["steady_rows"] > 500
    la, steps = check_latency(good, "left", params, 500)
    assert la.passed and len(steps["steps"]) == 1
    assert steps["steps"][0]["lag_63_s"] == pytest.approx(0.01 + 0.03, abs=0.01)
    la_slow, _ = check_latency(slow, "left", params, 500)
    assert not la_slow.passed
    bad = _signals(0.01)
    bad.columns["wheel_left_meas_radps"][-600:] = 0.0   # the wheel stopped following
    assert not check_tracking(bad, "left", params, 500)[0].passed


def test_wheels_lifted_confirmation() -> None:
    class Tty:
        def __init__(self, text: str) -> None:
            self.text = text

        def isatty(self) -> bool:
            return True

        def readline(self) -> str:
            return self.text

    class Sink:
        def write(self, s: str) -> None:
            pass

        def flush(self) -> None:
            pass

    assert confirm_wheels_lifted(True, Tty(""), Sink())  # type: ignore[arg-type]
    assert confirm_wheels_lifted(False, Tty("lifted\n"), Sink())  # type: ignore[arg-type]
    assert not confirm_wheels_lifted(False, Tty("yes\n"), Sink())  # type: ignore[arg-type]
    with open(os.devnull) as not_a_tty:
        assert not confirm_wheels_lifted(False, not_a_tty, Sink())  # type: ignore[arg-type]


def test_realtime_requests_are_reported() -> None:
    rt = apply_realtime(None, None)
    assert rt == {"sched_fifo": "not requested", "affinity": "not requested"}
    rt = apply_realtime(1000, 10_000)   # out of range everywhere: refused with the reason
    assert rt["sched_fifo"].startswith("SCHED_FIFO refused: ")
    assert rt["affinity"].startswith("affinity refused: ")


def test_slack_gc_next_deadline_and_tap() -> None:
    for rate in (150, 500):
        for now in (0, 1, 6_666_666, 6_666_667, 123_456_789):
            d = SlackGc.next_deadline(now, rate)
            k = d * rate // 1_000_000_000
            prev = [j * 1_000_000_000 // rate for j in range(k + 2)]
            assert d == min(x for x in prev if x > now)
    ids = {s: (oc.arbitration_id(n, oc.CMD_HEARTBEAT),
               oc.arbitration_id(n, oc.CMD_GET_ENCODER_ESTIMATES))
           for s, n in (("left", 0), ("right", 1))}
    tap = DriveFrameTap(ids, {"left": 0, "right": 1})
    hb = can.Message(arbitration_id=oc.arbitration_id(1, oc.CMD_HEARTBEAT), timestamp=0.5,
                     is_extended_id=False, data=bytes(8))
    rtr = can.Message(arbitration_id=oc.arbitration_id(0, oc.CMD_GET_ENCODER_ESTIMATES),
                      is_extended_id=False, is_remote_frame=True, dlc=8)
    tap(hb)
    tap(rtr)
    assert tap.heartbeats == {"left": [], "right": [0.5]} and tap.encoders["left"] == []


# -- the live view on the bench -------------------------------------------------------------
def _rerun_server(tmp: Path) -> tuple[subprocess.Popen[bytes], str, Path]:
    """``rerun --port P --save received.rrd``, a gRPC server that stores what it receives
    (the viewer binary itself: the ``rerun`` wrapper would leave it running, orphaned)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    received = tmp / "received.rrd"
    proc = start([rerun_binary(), "--port", str(port), "--save", str(received)],
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(400):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.05)
    return proc, f"rerun+http://127.0.0.1:{port}/proxy", received


def test_bench_live_view_streams_to_a_grpc_server(group: str, tmp_path: Path,
                                                  procs: list[subprocess.Popen[str]]) -> None:
    import re

    server, url, received = _rerun_server(tmp_path)
    try:
        procs.append(_sim(group))
        out = tmp_path / "out"
        b = _bench([str(_scenario(tmp_path, 3.0)),
                    *_udp_args(group, out, "--wheels-lifted", "--live", url)], procs)
        _stdout, stderr = b.communicate(timeout=60)
        assert b.returncode in (0, 1), stderr
        assert (out / "bench_fwd" / "trace.rrd").is_file()
    finally:
        end(server)   # it has written what it received
    stats = subprocess.run([rerun_binary(), "rrd", "stats", str(received)], capture_output=True,
                           text=True, timeout=120, check=True).stdout
    got = set(re.findall(r"^(/[^:\s]*): \d+$", stats, flags=re.MULTILINE))
    assert {"/velocity/v", "/wheels/left", "/state/controller", "/path/world/trail",
            "/events/state"} <= got, sorted(got)
    # the CAN log this bench session wrote goes through hil check-log
    from hil.cli.main import main as hil_main

    # (its agreement with the run is test_emulated_bench_end_to_end's: here it is read)
    assert hil_main(["check-log", str(out / "bench_fwd" / "can.blf"), "--scenario",
                     str(tmp_path / "bench_fwd.yaml"), "--wall-clock",
                     "--out", str(tmp_path / "checked"), "--no-trace"]) in (0, 1)
    checked = _checks(_report(tmp_path / "checked")["scenarios"][0])
    assert all(checked[n]["verdict"] == "pass" for n in
               ("speed.v_max", "speed.v_back_max", "speed.omega_max", "speed.wheel_max"))


def test_bench_live_url_not_answering_refused_before_any_frame(
        group: str, listener: FrameListener, tmp_path: Path,
        procs: list[subprocess.Popen[str]]) -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    b = _bench([str(_scenario(tmp_path, 3.0)), *_udp_args(
        group, out, "--wheels-lifted", "--live", f"rerun+http://127.0.0.1:{port}/proxy")], procs)
    _, stderr = b.communicate(timeout=30)
    time.sleep(0.3)
    assert b.returncode == 2
    assert stderr.strip().count("\n") == 0 and "--live" in stderr
    assert listener.frames == [] and not out.exists()
