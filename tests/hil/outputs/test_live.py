"""The live view (``--live``): a run streamed to a Rerun gRPC server started by the test,
which receives the run's entities while trace.rrd is still written; a URL that does not
answer is refused before the run (exit 2, nothing written) unless ``--live-optional``."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.cli.main import main
from tests.support.processes import end, rerun_binary, start

#: judged against the wall clock: scripts/test runs this module in its serial pass,
#: never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock

#: the viewer binary itself, not the ``rerun`` wrapper (which would leave it orphaned)
RERUN = rerun_binary()
SCENARIO = """\
description: the live view test (a short drive, then a sensor fault)
vehicle: qolo
duration_s: 3
golden: none
input:
  - {t_s: 0, posture: neutral}
  - {t_s: 0.8, posture: turn_left, ramp_s: 0.3}
faults:
  - {t_s: 2.5, kind: sensor_nan, channel: fsr2}
course:
  - {name: start, x_m: 0.0, y_m: 0.0}
"""
#: entities the live view must receive (README, "What is where")
ENTITIES = ("/velocity/v", "/velocity/omega", "/wheels/left", "/state/controller",
            "/path/world/trail", "/events/state", "/can/bus_load", "/summary/run",
            "/pressure/cop/value")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _entities(rrd: Path) -> set[str]:
    """Entity paths in an .rrd, from ``rerun rrd stats`` ("/path: N" lines)."""
    out = subprocess.run([RERUN, "rrd", "stats", str(rrd)], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    return set(re.findall(r"^(/[^:\s]*): \d+$", out, flags=re.MULTILINE))


@pytest.fixture
def grpc_server(tmp_path: Path):
    """``rerun --port P --save received.rrd``: a gRPC server that stores what it receives."""
    if not Path(RERUN).exists():
        pytest.skip("no rerun binary")
    port, received = _free_port(), tmp_path / "received.rrd"
    proc = start([RERUN, "--port", str(port), "--save", str(received)],
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(400):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.05)
        else:
            pytest.fail("the rerun gRPC server did not start")
        yield f"rerun+http://127.0.0.1:{port}/proxy", received, proc
    finally:
        end(proc)


@pytest.mark.parametrize("realtime", [False, True], ids=["sim", "realtime"])
def test_live_server_receives_the_runs_entities(tmp_path: Path, grpc_server,
                                                realtime: bool) -> None:
    url, received, proc = grpc_server
    scn = tmp_path / "live.yaml"
    scn.write_text(SCENARIO)
    out = tmp_path / "out"
    argv = ["run", str(scn), "--out", str(out), "-q", "--live", url]
    rc = main(argv + (["--realtime"] if realtime else []))
    assert rc in (0, 1)  # a loaded machine may fail wall-clock timing checks; not the point
    local = out / "live" / "trace.rrd"
    assert local.is_file()
    assert end(proc) is not None  # the server has written what it received, and exits
    got, saved = _entities(received), _entities(local)
    assert set(ENTITIES) <= got, sorted(got)
    assert set(ENTITIES) <= saved
    assert got == saved  # the same entities in the viewer and in the file


def test_live_url_that_does_not_answer_is_refused(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    scn = tmp_path / "live.yaml"
    scn.write_text(SCENARIO)
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "-q", "--live", url]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--live" in err and "--live-optional" in err
    assert not out.exists()  # refused before the run: nothing written
    assert main(["run", str(scn), "--out", str(out), "-q", "--live", "http://x"]) == 2
    capsys.readouterr()
    # --live-optional: goes on with trace.rrd only, and says so
    assert main(["run", str(scn), "--out", str(out), "-q", "--live", url,
                 "--live-optional"]) == 0
    assert "going on with trace.rrd only" in capsys.readouterr().err
    assert (out / "live" / "trace.rrd").is_file()


def test_ctrl_c_during_a_live_run_keeps_a_complete_trace(tmp_path: Path, grpc_server) -> None:
    """Ctrl-C at a terminal signals the whole process group, the live process too: it
    ignores it, and the run closes the trace with what was recorded (a valid .rrd)."""
    import json
    import os
    import signal

    url, _received, _proc = grpc_server
    scn = tmp_path / "live.yaml"
    scn.write_text(SCENARIO.replace("duration_s: 3", "duration_s: 30"))
    out = tmp_path / "out"
    proc = start([sys.executable, "-m", "hil.cli.main", "run", str(scn), "--out",
                  str(out), "--realtime", "--live", url],
                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1200):  # until the run has begun (its folder is made at the start)
            if (out / "live").is_dir() or proc.poll() is not None:
                break
            time.sleep(0.1)
        time.sleep(4.0)  # a few seconds into the 30 s wall-clock run
        assert proc.poll() is None, "the run ended before Ctrl-C"
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        end(proc, signal.SIGKILL)   # the run and its live process, if the test failed early
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr + stdout
    trace = out / "live" / "trace.rrd"
    verify = subprocess.run([RERUN, "rrd", "verify", str(trace)], capture_output=True,
                            text=True, timeout=120, check=False)
    assert verify.returncode == 0, verify.stderr[-2000:]
    assert {"/velocity/v", "/state/controller"} <= _entities(trace)
    assert json.loads((out / "report.json").read_text())["meta"]["interrupted"] is True
